import sys

from forceobs.cli import main

sys.exit(main())
