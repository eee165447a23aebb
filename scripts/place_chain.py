"""results/diagnostics/place_chain.md: what the downstream chain loses (grasped targets not placed, visible
targets not grasped, each by reason), from the evaluation records of the place-chain piles, 100 random
12-object piles of the validation range (aer.seeds.PLACE_CHAIN_FIRST: 300200-300299) with random pushes.

Each section's records are made by its command (2 workers, resumable), then this script writes the report:

    python scripts/evaluate.py --method random --first-seed 300200 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain/before
    python scripts/place_chain.py

"before" ran at the commit before issue 19's changes (its records name it), "fb323fe", "286ebba",
"a2ac233", "b7fbbd3", "fb34e86", "48aafd4", "56a9602", "c18af48", "e0635ff", "2c637cc", "3b60e1a" and "ceafe06" at those commits (rounds of fixes), "after" at 0a25f2b; the paired sections
compare the last with the first and with the one before it. A section whose folder has no records yet is
left out.
"""

from pathlib import Path

from aer.preflight import require_repo_root

FOLDER = Path("results/diagnostics/place_chain")
SECTIONS = ("before", "fb323fe", "286ebba", "a2ac233", "after", "b7fbbd3", "fb34e86", "48aafd4", "56a9602", "c18af48", "e0635ff", "2c637cc", "3b60e1a", "ceafe06")

if __name__ == "__main__":
    require_repo_root()
    from aer.diagnostics.place_chain import write_report
    from aer.seeds import PLACE_CHAIN_FIRST

    command = ("python scripts/evaluate.py --method random --first-seed {first} --episodes 100 --workers 2 --out-dir {folder}")
    sections = [(name, FOLDER / name, command.format(first=PLACE_CHAIN_FIRST, folder=FOLDER / name)) for name in SECTIONS if any((FOLDER / name).glob("*.jsonl"))]
    if not sections:
        raise SystemExit(f"error: no evaluation records under {FOLDER}/{{{','.join(SECTIONS)}}}: run the evaluate command in this script's docstring first")
    print(write_report(sections, FOLDER.with_suffix(".md")))
