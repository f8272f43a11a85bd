from secmarl.cli import main
import sys
sys.exit(main())
