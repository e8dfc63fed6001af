"""The ``dgf-mav`` command: one module per subcommand, shared argument types and console output;
exit codes mapped once in :mod:`main`. Only this package sees every other one."""
from dgf_mav.cli.main import main

__all__ = ["main"]
