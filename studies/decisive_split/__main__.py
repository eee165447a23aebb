"""Success within a push budget on a probe's scene files (studies/decisive_split/README.md, manifest.json).

    python -m studies.decisive_split results/... (the evaluation folder) [scene-set label]
"""

import shlex
import sys
from pathlib import Path

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from studies.decisive_split.study import report

    eval_dir = Path(sys.argv[1])
    print(report(eval_dir, sys.argv[2] if len(sys.argv) > 2 else "scenes", shlex.join(["python", "-m", "studies.decisive_split", *sys.argv[1:]])))
