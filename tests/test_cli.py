import pytest

from overactuated.cli import main
from overactuated.errors import InputError
from overactuated.studies import run_studies


def test_unknown_study_is_rejected(tmp_path, capsys):
    assert main(["reproduce", "no-such-study", "--out", str(tmp_path)]) == 2
    assert "study name must be one of" in capsys.readouterr().err
    with pytest.raises(InputError):
        run_studies(["no-such-study"], tmp_path)


def test_list_runs(capsys):
    assert main(["list"]) == 0
