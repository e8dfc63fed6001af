"""The layering contracts in pyproject.toml ([tool.importlinter]) hold: core imports nothing of
ours outside itself (and no asyncio/sockets/pymavlink), link knows nothing of control, flight,
mission or sim, the mock stands alone, and only the CLI sees everything."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.timeout(300)
def test_import_contracts_are_kept() -> None:
    proc = subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import lint_imports; "
                           "sys.exit(lint_imports(no_cache=True, no_logo=True))"],
                          cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout



def test_no_module_is_over_400_lines() -> None:
    """One job per module: a module that grows past 400 lines is doing two (the layout rule)."""
    long = {str(p.relative_to(ROOT)): n for pkg in ("dgf_mav", "mock_autopilot") for p in (ROOT / pkg).rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 400}
    assert not long, long
