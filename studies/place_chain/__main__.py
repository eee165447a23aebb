"""The place-chain reports (studies/place_chain/place_chain*.md): what the downstream chain loses (grasped
targets not placed, visible targets not grasped, each by reason) on 100 random 12-object validation piles
per report, with random pushes, one section per commit compared. The piles, sections and commits are in
studies/place_chain/manifest.json; the records in results/archive/place_chain/<report>/<section>/.

Each section's records are made by the manifest's command, run from a checkout of the section's commit:

    python scripts/evaluate.py --method random --first-seed 300700 --episodes 100 --workers 2 \
        --out-dir results/archive/place_chain/place_chain_held_out_3/<commit>
    python -m studies.place_chain

Each report pairs its last section with its first and with the one before it; a section whose folder has no
records yet is left out.
"""

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from studies.place_chain.study import write_reports

    for text in write_reports():
        print(text)
