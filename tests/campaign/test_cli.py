"""``tiltrotor-sim campaign``: examples print, bad specs and occupied folders are refused before any cluster starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.offline.campaign.spec import example_text
from sitl.offline.sim_cli import main


def test_example_prints_a_shipped_spec(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "example", "seed-claims-realistic"]) == 0
    assert capsys.readouterr().out == example_text("seed-claims-realistic")
    with pytest.raises(SystemExit):
        main(["campaign", "example", "nope"])


def test_a_bad_spec_is_refused_naming_the_key_and_creates_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(example_text("small").replace("draws = 4", "draws = -4"))
    assert main(["campaign", "run", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "[campaign]: draws must be an integer" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert main(["campaign", "run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "cannot read campaign spec" in capsys.readouterr().err


def test_a_folder_of_another_campaign_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "data.csv").write_text("1,2\n")
    spec = tmp_path / "small.toml"
    spec.write_text(example_text("small"))
    assert main(["campaign", "run", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "is not a campaign folder" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["data.csv"]
    assert main(["campaign", "report", str(tmp_path / "out")]) == 2
    assert "not a campaign folder" in capsys.readouterr().err
