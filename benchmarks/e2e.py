"""The end-to-end benchmark as a script: the same as `giveway bench e2e`.

    python benchmarks/e2e.py --agents 10,50,100,200,500 --rate 10 --seconds 30 --json e2e.json --plot e2e.png
"""

import sys

from giveway.bench.cli import main_argv

if __name__ == "__main__":
    sys.exit(main_argv(["e2e", *sys.argv[1:]]))
