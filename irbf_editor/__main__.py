import sys

from .app import main

if __name__ == "__main__":  # not when a "spawn" worker process imports this module
    sys.exit(main())
