"""``bridgelife life``: JSON output, plot, and one-line errors."""

import json

import pytest

from experiments.cli import main


def test_life_json_and_plot_on_the_quick_preset(capsys, tmp_path):
    from importlib import resources

    cfg = resources.files("experiments").joinpath("configs/quick.toml")
    png = tmp_path / "beta.png"
    assert main(["life", "--config", str(cfg), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["target_beta"] == 3.5
    # fatigue life apart from the plate-consumption (section-loss) life; the system is the
    # earlier of the two (quick: marine carbon steel, B truncated at 1: no plate is consumed
    # at beta 3.5 within 30 years, so fatigue governs)
    assert out["life_years"] == 15.0
    assert out["section_loss_life_years"] is None and out["system_life_years"] == 15.0
    assert out["governing"] == "fatigue"
    years = [r["year"] for r in out["curve"]]
    assert years == [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
    betas = [r["beta"] for r in out["curve"]]
    assert all(b1 > b2 for b1, b2 in zip(betas, betas[1:], strict=False))
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    "extra, match",
    [
        ("[reliability]\ntarget_beta = -1.0\n", "target_beta must be > 0"),
        ('[reliability.stress]\nsource = "fft"\n', "source must be"),
        ("[reliability]\nfoo = 1\n", "unknown key"),
    ],
)
def test_bad_reliability_sections_exit_2_with_one_line(tmp_path, capsys, extra, match):
    from importlib import resources

    text = resources.files("experiments").joinpath("configs/quick.toml").read_text()
    text = text[: text.index("\n[reliability]")] + "\n" + extra
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert main(["life", "--config", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and err.startswith("bridgelife: error:")


def test_surrogate_source_without_model_exit_2(capsys):
    assert main(["life"]) == 2  # paper.toml: source surrogate, no --model
    assert "needs a trained model" in capsys.readouterr().err
