"""results/diagnostics/place_chain.md: what the downstream chain loses (grasped targets not placed, visible
targets not grasped, each by reason), from the evaluation records of the place-chain piles, 100 random
12-object piles of the validation range (aer.seeds.PLACE_CHAIN_FIRST: 300200-300299) with random pushes;
results/diagnostics/place_chain_fresh.md: the same on 100 fresh validation piles (aer.seeds.PLACE_CHAIN_FRESH_FIRST:
300400-300499) whose losses chose only the round at 80d9130; results/diagnostics/place_chain_held_out.md: the
same on 100 held-out validation piles (aer.seeds.PLACE_CHAIN_HELD_OUT_FIRST: 300500-300599), run before issue
19, at 80d9130 and at 880fafb (one of their losses, 300590, chose its fix), then at 523b8b5 (their losses
chose that round); results/diagnostics/place_chain_held_out_2.md: the same on the second held-out piles
(aer.seeds.PLACE_CHAIN_HELD_OUT_2_FIRST: 300600-300699), run only before and after that round.

Each section's records are made by its command (2 workers, resumable), run from a checkout of the
section's commit (the sections and their commits: aer.diagnostics.place_chain.REPORTS), then this script
writes the reports:

    python scripts/evaluate.py --method random --first-seed 300200 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain/before
    python scripts/evaluate.py --method random --first-seed 300600 --episodes 100 --workers 2 --out-dir results/diagnostics/place_chain_held_out_2/before
    python scripts/place_chain.py

Each report pairs its last section with its first and with the one before it; a section whose folder has no
records yet is left out.
"""

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.diagnostics.place_chain import write_reports

    for text in write_reports():
        print(text)
