import sys

from lfd.cli import main

sys.exit(main())
