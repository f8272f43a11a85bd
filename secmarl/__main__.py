import sys

from secmarl.cli import main

sys.exit(main())
