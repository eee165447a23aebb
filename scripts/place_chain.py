"""results/diagnostics/place_chain.md: what the downstream chain loses (grasped targets not placed, visible
targets not grasped, each by reason), from the evaluation records of the place-chain piles, 100 random
12-object piles of the validation range (aer.seeds.PLACE_CHAIN_FIRST: 300200-300299) with random pushes;
results/diagnostics/place_chain_fresh.md: the same on 100 fresh validation piles (aer.seeds.PLACE_CHAIN_FRESH_FIRST:
300400-300499) whose losses chose only the round at 80d9130; results/diagnostics/place_chain_held_out.md: the
same on 100 held-out validation piles (aer.seeds.PLACE_CHAIN_HELD_OUT_FIRST: 300500-300599), run before issue
19, at 80d9130 and at 880fafb (whose fix one of their losses, 300590, chose).

Each section's records are made by its command (2 workers, resumable), run from a checkout of the
section's commit, then this script writes the reports:

    python scripts/evaluate.py --method random --first-seed 300200 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain/before
    python scripts/evaluate.py --method random --first-seed 300400 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain_fresh/before
    python scripts/evaluate.py --method random --first-seed 300500 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain_held_out/before
    python scripts/place_chain.py

"before" ran at the commit before issue 19 (e8e26cf), "after" at 0a25f2b, "6d48e13" at ceafe06's code, every
other section at its commit (rounds of fixes; the records name it). Each report pairs its last section with
its first and with the one before it; a section whose folder has no records yet is left out.
"""

from pathlib import Path

from aer.preflight import require_repo_root

CHAIN = Path("results/diagnostics/place_chain")
SECTIONS = ("before", "fb323fe", "286ebba", "a2ac233", "after", "b7fbbd3", "fb34e86", "48aafd4", "56a9602", "c18af48", "e0635ff", "2c637cc", "3b60e1a",
            "ceafe06", "80d9130")
FRESH = Path("results/diagnostics/place_chain_fresh")
FRESH_SECTIONS = ("before", "6d48e13", "80d9130")
HELD_OUT = Path("results/diagnostics/place_chain_held_out")
HELD_OUT_SECTIONS = ("before", "80d9130", "880fafb")
COMMAND = "python scripts/evaluate.py --method random --first-seed {first} --episodes 100 --workers 2 --out-dir {folder}"

if __name__ == "__main__":
    require_repo_root()
    from aer.diagnostics.place_chain import write_report
    from aer.seeds import PLACE_CHAIN_FIRST, PLACE_CHAIN_FRESH_FIRST, PLACE_CHAIN_HELD_OUT_FIRST

    reports = ((CHAIN, SECTIONS, PLACE_CHAIN_FIRST), (FRESH, FRESH_SECTIONS, PLACE_CHAIN_FRESH_FIRST), (HELD_OUT, HELD_OUT_SECTIONS, PLACE_CHAIN_HELD_OUT_FIRST))
    for folder, names, first in reports:
        sections = [(name, folder / name, COMMAND.format(first=first, folder=folder / name)) for name in names if any((folder / name).glob("*.jsonl"))]
        if not sections:
            raise SystemExit(f"error: no evaluation records under {folder}/{{{','.join(names)}}}: run the evaluate commands in this script's docstring first")
        print(write_report(sections, folder.with_suffix(".md")))
