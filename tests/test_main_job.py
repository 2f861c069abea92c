"""The main job ``workbench run`` and its report, on a small configuration."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import shutil
import subprocess

import pandas as pd
import pytest

from filters.errors import ConfigError
from reports.tables import format_number
from workbench.cli import main
from workbench.study.config import StudyConfig, default_config_text

# one pytest-xdist worker runs this module: its module fixtures are costly to build twice
pytestmark = pytest.mark.xdist_group("test_main_job")

SMALL = """
[study]
trajectories = ["T1"]
uncertainties = ["U1"]
differentiations = ["D1"]
duration = 4.0
monte_carlo_draws = 5
[study.collision]
first = 0.5
spacing = 0.55
duration = 0.3
"""


def test_printed_default_config_is_the_default(capsys):
    assert main(["run", "--print-config"]) == 0
    printed = capsys.readouterr().out
    assert printed == default_config_text()
    parsed = StudyConfig.from_text(printed, source="printed")
    assert dataclasses.replace(parsed, source="<default>") == StudyConfig()


def test_unknown_key_is_refused_with_its_path(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("[study]\nrobots = 'tx40'\n")
    assert main(["run", str(path), "--quiet"]) == 2
    assert "unknown key study.robots" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=r"study\.k = -1\.0 must be > 0"):
        StudyConfig.from_text("[study]\nk = -1.0\n", source="text")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """``workbench run`` of :data:`SMALL`, once for the module: its folder and its console."""
    folder = tmp_path_factory.mktemp("run")
    config = folder / "run.toml"
    config.write_text(SMALL)
    console = io.StringIO()
    with contextlib.redirect_stdout(console):
        assert main(["run", str(config), "--out", str(folder / "report"), "--quiet"]) == 0
    return folder / "report", console.getvalue()


@pytest.fixture(scope="module")
def report_dir(small_run):
    return small_run[0]


def test_report_is_self_contained_with_every_part(report_dir):
    html = (report_dir / "report.html").read_text()
    for heading in (
        "Findings",
        "Frequency responses (Fig. 1)",
        "Noise-variance gains (Table I)",
        "Uncertainty-induced errors",
        "Detection",
        "Detectors compared",
        "Provenance",
    ):
        assert f">{heading}</h2>" in html, heading  # a section, not the page title
    assert "http://" not in html and "https://" not in html
    assert html.count("data:image/png;base64,") >= 4  # Fig. 1, δτ^p, δτ^d, Fig. 5
    assert "1.00e+05" in html and "1.98e+10" in html  # Table I as printed in the paper


def test_figures_and_tables_are_written(report_dir):
    figures = {path.name for path in (report_dir / "figures").iterdir()}
    for stem in (
        "bode",
        "errors_T1_U1_D1_p",
        "errors_T1_U1_D1_d",
        "residual_collision",
        "residual_collision_run",
        "comparison",
        "errors_T1_U1_D1_observer-K30_p",  # the observer's errors, one pair per default gain
        "errors_T1_U1_D1_observer-K100_d",
    ):
        assert f"{stem}.png" in figures, stem
    # SVG for the figures a paper takes (Fig. 1, Fig. 5, the comparison), not the long series
    assert sorted(name for name in figures if name.endswith(".svg")) == [
        "bode.svg",
        "comparison.svg",
        "residual_collision.svg",
    ]
    for path in (report_dir / "figures").glob("*.png"):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    collision = pd.read_csv(report_dir / "tables" / "collision.csv")
    for _, rows in collision.groupby("detector"):  # direct-D1 and each observer gain
        assert list(rows["axis"]) == [1, 2, 3, 4, 5, 6]
    assert collision["detector"].nunique() >= 2
    assert (report_dir / "signals").is_dir()


def test_each_table_is_written_once(report_dir):
    """The study's tables are in tables/ only (one CSV each, at full precision), and the report
    shows their numbers."""
    assert not list(report_dir.glob("*.csv"))  # no second copy beside tables/
    names = sorted(p.name for p in (report_dir / "tables").iterdir())
    for name in ("summary", "collision", "coverage", "comparison", "findings", "noise_gains"):
        assert names.count(f"{name}.csv") == 1, names
    collision = pd.read_csv(report_dir / "tables" / "collision.csv")
    html = (report_dir / "report.html").read_text()
    for value in collision["min_detectable"]:
        assert format_number(value) in html  # the verdicts table shows the computed values
    findings = pd.read_csv(report_dir / "tables" / "findings.csv")
    assert list(findings.columns) == ["group", "finding"]
    assert {"axis 1", "the whole study"} <= set(findings["group"])


def test_signals_are_compact_and_files_readable_by_all(report_dir):
    """Default signals: the records and the collision run only, torques in float32 and
    positions in float64 (exact multiples of κ), zstd-compressed; every file mode 0644."""
    import pyarrow.parquet as pq

    names = sorted(p.name for p in (report_dir / "signals").iterdir())
    assert names == [
        "record_T1.parquet",
        "record_T1_collision.parquet",
        "residual_T1-collision_U1_D1.parquet",
    ], names
    record = pq.read_table(report_dir / "signals" / "record_T1.parquet").schema
    assert str(record.field("tau_m1").type) == "float" and str(record.field("q_meas1").type) == (
        "double"
    )
    metadata = pq.read_metadata(report_dir / "signals" / "record_T1.parquet")
    assert metadata.row_group(0).column(1).compression == "ZSTD"
    modes = {p.relative_to(report_dir): p.stat().st_mode & 0o777 for p in report_dir.rglob("*")}
    assert {m for p, m in modes.items() if (report_dir / p).is_file()} == {0o644}, modes


def test_provenance_names_date_commit_inputs_and_the_configuration_as_run(report_dir):
    """The provenance block: date, version, commit, the SHA-256 of the robot file and of the
    plant FMU (reference: hashlib over the files themselves), and the configuration as run,
    which reads back to the configuration the study used."""
    import hashlib
    import html as markup

    from identification.catalog import catalog_path

    page = (report_dir / "report.html").read_text(encoding="utf-8")
    provenance = markup.unescape(page[page.index('id="provenance"') :])
    assert re.search(r"date \(UTC\)</th>|<td>date \(UTC\)</td>", provenance)
    assert re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", provenance)
    commit = r"<td>git commit</td><td>(?:[0-9a-f]{40}(?: \+ changes)?|not a git checkout)</td>"
    assert re.search(commit, provenance)
    robot = hashlib.sha256(catalog_path("tx40").read_bytes()).hexdigest()
    cell = r'<td(?: class="num")?>'
    assert re.search(f"<td>robot file</td><td>tx40.toml</td>{cell}{robot}</td>", provenance)
    fmu = re.search(f"<td>plant FMU</td><td>([^<]+)</td>{cell}([0-9a-f]{{64}})</td>", provenance)
    assert fmu, "the plant FMU's hash is listed"
    ran = provenance.split("Configuration, as run")[1].split("<pre>")[1].split("</pre>")[0]
    config = StudyConfig.from_text(ran, source="as run")
    assert config.duration == 4.0 and config.trajectories == ("T1",)
    assert config.monte_carlo_draws == 5 and config.collision.spacing == 0.55


CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Headless Chromium on a machine with no network (the flags keep it from calling out)."""

LAYOUT_PROBE = """<script>
window.addEventListener("load", () => {
  const verdicts = document.querySelector("table");
  const wraps = [...document.querySelectorAll(".table-wrap")];
  document.body.setAttribute("data-layout", JSON.stringify({
    viewport: [window.innerWidth, window.innerHeight],
    page_width: document.documentElement.scrollWidth,
    first_table_caption: verdicts.caption ? verdicts.caption.textContent : "",
    first_table_bottom: verdicts.getBoundingClientRect().bottom,
    first_table_overflow: verdicts.scrollWidth - verdicts.parentElement.clientWidth,
    wraps_beyond_page: wraps.filter(
      w => w.getBoundingClientRect().right > window.innerWidth + 1).length,
    tables_wider_than_page: wraps.filter(w => w.scrollWidth > w.clientWidth + 1).map(
      w => (w.querySelector("caption") || {}).textContent),
    tables: wraps.length,
    first_heading: document.querySelector("h2").textContent,
    verdicts_bottom: Math.max(...[...document.querySelector("section").querySelectorAll(
      "table")].map(t => t.getBoundingClientRect().bottom)),
  }));
});
</script>"""
"""Measures, in the browser, where the first table is and whether a table is wider than the page."""


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium")
def test_report_renders_in_a_headless_browser(report_dir, tmp_path):
    """A real browser loads report.html: a screenshot, and the layout measured by the page."""
    shot = tmp_path / "report.png"
    browse = ["chromium", *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}"]
    page = (report_dir / "report.html").as_uri()
    subprocess.run(
        [*browse, f"--screenshot={shot}", "--window-size=1280,1000", page],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    probed = tmp_path / "probed.html"
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    probed.write_text(html.replace("</body>", LAYOUT_PROBE + "</body>"), encoding="utf-8")
    dumped = subprocess.run(
        [*browse, "--window-size=1280,1000", "--virtual-time-budget=5000", "--dump-dom",
         probed.as_uri()],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout  # fmt: skip
    found = re.search(r'data-layout="([^"]*)"', dumped)
    assert found, "the page's layout probe did not run"
    layout = json.loads(found.group(1).replace("&quot;", '"'))
    width, height = layout["viewport"]
    assert "collision scenario" in layout["first_table_caption"]  # the verdicts come first
    assert layout["first_table_bottom"] <= height, layout  # ... within the first screen
    assert layout["verdicts_bottom"] <= height, layout  # every part of it
    assert layout["first_table_overflow"] <= 0, layout  # ... and not wider than the page
    assert layout["page_width"] <= width, layout  # no table pushes the page sideways
    assert layout["wraps_beyond_page"] == 0, layout
    # no table scrolls sideways inside its frame either: each fits the page's width
    assert layout["tables"] >= 5 and layout["tables_wider_than_page"] == [], layout
    assert layout["first_heading"] == "Verdicts", layout


def test_run_prints_the_verdict_table_of_the_report(small_run):
    """The console ends with the report's opening table: the same sentence, detectors, rows."""
    report, out = small_run
    assert "report:" in out
    context = next(line for line in out.splitlines() if line.startswith("Collision scenario"))
    assert "tx40" in context and "[T1, U1, D1]" in context
    html = (report / "report.html").read_text()
    assert html.index(">Verdicts</h2>") < html.index(">Findings</h2>")
    assert context.replace("·", "&middot;") in html or context in html
    collision = pd.read_csv(report / "tables" / "collision.csv")
    table = out[out.index(context) :]  # the verdict table ends the output, after the findings
    assert out.index("Findings") < out.index(context)
    rows = [line.split() for line in table.splitlines() if re.match(r"^[1-6] ", line)][:6]
    assert [int(row[0]) for row in rows] == [1, 2, 3, 4, 5, 6]
    for detector in collision["detector"].unique():
        assert detector in out and f">{detector}</th>" in html
    for row, (_, expected) in zip(rows, collision.groupby("axis"), strict=True):
        # the first group is the scenario's direct residual: its thr and min, three digits
        first = expected.iloc[0]
        assert row[1:3] == [
            f"{first.threshold_at_collision:.3g}",
            f"{first.min_detectable:.3g}",
        ]


def test_report_with_an_identification_estimate_has_the_identification_part(tmp_path):
    """uncertainties = ["estimate"]: χ* and Σ come from an estimate.json (here identified on
    model-generated torques with 0.1 N·m noise); the report gains its identification section."""
    import numpy as np

    from identification import DynamicModel, load_robot
    from identification.least_squares import estimate
    from identification.observation import observation_problem
    from tests.helpers import random_states

    model = DynamicModel(load_robot("tx40"))
    q, qd, qdd = random_states(model.robot, 300, seed=90)
    tau = model.inverse_dynamics(q, qd, qdd) + np.random.default_rng(91).normal(size=q.shape) * 0.1
    path = estimate(observation_problem(model, (q, qd, qdd), tau)).save(tmp_path / "est.json")
    config = tmp_path / "run.toml"
    config.write_text(
        SMALL.replace('uncertainties = ["U1"]', 'uncertainties = ["estimate"]')
        .replace("[study.collision]", '[study.collision]\nuncertainty = "estimate"')
        .replace(
            "[study]\n",
            f'[study]\nestimate = "{path}"\nobserver_gains = []\nobserver_kappas = []\n'
            "observer_speeds = []\n",
            1,
        )
    )
    assert main(["run", str(config), "--out", str(tmp_path / "rep"), "--quiet"]) == 0
    html = (tmp_path / "rep" / "report.html").read_text()
    assert ">Identification</h2>" in html and "ZZ1R" in html
    assert (tmp_path / "rep" / "tables" / "estimate.csv").exists()
