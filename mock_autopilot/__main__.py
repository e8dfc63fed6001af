from mock_autopilot.cli import main
import sys
sys.exit(main())
