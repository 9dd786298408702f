import sys

from tdem.cli import main

sys.exit(main())
