import sys

from paddysim.cli import main

sys.exit(main())
