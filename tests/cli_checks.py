"""What the CLI tests share: how a refusal must look (one stderr line, exit status 2, no traceback)."""
import pytest


def refused(main, argv, capsys) -> str:
    """The one stderr line of a CLI refusing `argv` with exit status 2 (no traceback)."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]
