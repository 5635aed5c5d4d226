import sys

from gyroviz.cli import main

sys.exit(main())
