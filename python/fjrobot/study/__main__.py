"""python -m fjrobot.study STUDY.toml [options]"""

import sys

from . import main

sys.exit(main(sys.argv[1:]))
