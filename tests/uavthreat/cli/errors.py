"""The check every command-line error test makes: one ``uavthreat: error:`` line, exit 2."""

from __future__ import annotations

from uavthreat.cli import parser as cli


def one_error_line(capsys, argv) -> str:
    """Run ``uavthreat argv``; assert it exits 2 with one error line and no traceback on
    stderr; return that line."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, out, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uavthreat: error: "), err
    return lines[0]
