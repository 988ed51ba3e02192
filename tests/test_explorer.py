"""The sweep's traces (traces.parquet) and its explorer (explore.html): what the files hold, the
command lines that re-run an instance, the explore command, and the page itself in headless
Chromium (Debian's chromium package, driven by Playwright)."""

import json
import pathlib
import re
import shlex
import shutil
import tempfile

import numpy as np
import pandas as pd
import pytest

from cmsweep.cli import main
from cmsweep.pipeline import traces as trace_files
from cmsweep.reports.explorer import decode_cell

STEPS = 60
TINY = ["grid", "--a", "1.5,1.6", "--eps", "0,0.3", "--ics", "2", "--steps", str(STEPS), "--quiet",
        "--backend", "mujoco"]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if pathlib.Path("/usr/bin/chromium").exists() else None)
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("explore") / "tiny"
    assert main(TINY + ["--chunk", "3", "--out", str(out)]) == 0
    return out


def page_parts(path):
    """(the page's data object, its traces text) read back from explore.html."""
    html = pathlib.Path(path).read_text(encoding="utf-8")
    data = re.search(r'<script type="application/json" id="explorer-data">(.*?)</script>', html, re.S).group(1)
    blob = re.search(r'<script type="text/plain" id="explorer-traces">(.*?)</script>', html, re.S).group(1)
    return json.loads(data), blob.strip()


def fill(template, data, cell_row, k):
    """A command template of the page filled for instance k of a cell row, as the page fills it."""
    cells, inst = data["cells"]["data"], data["instances"]["data"]
    i = cells["_first"][cell_row] + k
    values = {p.replace(".", "__"): cells[p][cell_row] for p in data["params"]}
    values |= {"cell": cells["cell"][cell_row], "ic": inst["ic"][i], "seed": inst["seed"][i]}
    return template.format(**values)


def test_traces_hold_every_instance_in_instance_order(sweep_dir):
    inst = pd.read_parquet(sweep_dir / "instances.parquet")
    tr = trace_files.read(sweep_dir)
    assert len(list((sweep_dir / "chunks").glob("traces-*.parquet"))) == 3      # one per chunk of 3
    assert tr["cell"].tolist() == inst["cell"].tolist() and tr["ic"].tolist() == inst["ic"].tolist()
    assert tr["xy"].shape == (8, STEPS, 2) and tr["xy"].dtype == np.float32
    assert tr["u_out"].shape == (8, trace_files.U_OUT_STEPS, 12) and tr["u_out_first_step"] == STEPS - 50
    assert tr["meta"]["config"]["ics"] == 2
    assert np.isfinite(tr["xy"]).all() and np.ptp(tr["xy"][:, :, 0], axis=1).min() > 1e-3   # every body moved
    assert len({tr["xy"][i].tobytes() for i in range(8)}) == 8                              # eight different runs


def test_run_command_of_the_page_reproduces_the_stored_trace(sweep_dir, tmp_path, monkeypatch):
    """The page's `run` line for the last IC of the last cell, run as printed, gives the trace that
    traces.parquet holds for that instance (float64 rounded to float32, bit for bit)."""
    data, _ = page_parts(sweep_dir / "explore.html")
    last = len(data["cells"]["data"]["cell"]) - 1
    cmd = fill(data["commands"]["run"], data, last, 1)
    assert cmd.startswith("python -m cmsweep run ") and "--seed 1" in cmd and "--backend mujoco" in cmd
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(cmd)[3:] + ["--no-plot"]) == 0
    run = pd.read_parquet(next(tmp_path.glob("*.parquet")))
    tr = trace_files.read(sweep_dir)
    i = len(tr["cell"]) - 1
    np.testing.assert_array_equal(run[["x", "y"]].to_numpy().astype(np.float32), tr["xy"][i])
    u = run[[f"u_out_{e}" for e in range(12)]].to_numpy()[-trace_files.U_OUT_STEPS:]
    np.testing.assert_array_equal(u.astype(np.float32), tr["u_out"][i])


def test_render_command_names_the_same_instance(sweep_dir, tmp_path):
    """The page's `render` line writes a one-cell spec and picks the IC: that spec's instance is
    the sweep's (parameters and initial u)."""
    from cmsweep.api import make_sweep
    from cmsweep.config.spec import sweep_from

    data, _ = page_parts(sweep_dir / "explore.html")
    cmd = fill(data["commands"]["render"], data, 2, 1)
    printf, render = cmd.split(" && ")
    words = shlex.split(printf)
    assert words[:2] == ["printf", "%s\\n"] and words[-2] == ">"
    spec = tmp_path / words[-1]
    spec.write_text("\n".join(words[2:-2]) + "\n")
    args = shlex.split(render)
    ic = int(args[args.index("--ic") + 1])
    one = sweep_from(str(spec)).instance(0, ic, 12)
    grid = make_sweep(a="1.5,1.6", eps="0,0.3", ics=2, steps=STEPS).instance(data["cells"]["data"]["cell"][2], 1, 12)
    assert ic == 1 and (one.a, one.eps1, one.eps2, one.gains) == (grid.a, grid.eps1, grid.eps2, grid.gains)
    np.testing.assert_array_equal(one.u0, grid.u0)
    assert args[3:5] == ["render", "--spec"] and args[-2] == "--out"


def test_page_is_self_contained_and_embeds_the_traces(sweep_dir):
    html = (sweep_dir / "explore.html").read_text(encoding="utf-8")
    tags = re.findall(r"<script[^>]*>", html)
    assert len(tags) == 4 and not any("src=" in t for t in tags)
    markup = re.sub(r"(<script[^>]*>).*?</script>", r"\1", html, flags=re.S)     # the page outside its scripts
    assert not re.search(r"<link\b|<img\b|@import|<iframe\b|url\(|https?:", markup, re.I)
    assert "window.vegaEmbed=" in html and "window.vegaLite=" in html         # the libraries, inlined
    data, blob = page_parts(sweep_dir / "explore.html")
    assert [a["key"] for a in data["axes"]] == ["a", "eps1"] and data["axes"][1]["label"] == "ε1 = ε2"
    assert data["cells"]["data"]["_n"] == [2, 2, 2, 2] and len(data["instances"]["data"]["ic"]) == 8
    assert [m["column"] for m in data["maps"]] == ["p_ordered", "majority_class", "p_true_ordered"]
    tr = trace_files.read(sweep_dir)
    lines = blob.split("\n")
    assert len(lines) == 4
    for j in range(4):
        for k, (xy, u) in enumerate(decode_cell(blob, data["traces"], j)):
            i = data["cells"]["data"]["_first"][j] + k
            for got, want in ((xy[:, 0], tr["xy"][i, :, 0]), (xy[:, 1], tr["xy"][i, :, 1]), (u, tr["u_out"][i])):
                span = float(np.ptp(want))
                assert np.abs(got - want).max() <= span / 508 * 1.001 + 1e-7   # half an 8-bit step


def test_no_traces_then_traces_again(tmp_path, capsys):
    out = tmp_path / "plain"
    assert main(TINY + ["--chunk", "4", "--no-traces", "--out", str(out)]) == 0
    assert not (out / "traces.parquet").exists() and not list((out / "chunks").glob("traces-*"))
    data, blob = page_parts(out / "explore.html")
    assert data["traces"] is None and blob == ""
    first = (out / "instances.parquet").read_bytes()
    capsys.readouterr()
    assert main(TINY + ["--out", str(out)]) == 0                   # the same sweep, now with traces
    assert "2 chunk(s) on disk have no traces" in capsys.readouterr().err
    assert (out / "instances.parquet").read_bytes() == first
    assert trace_files.read(out)["xy"].shape == (8, STEPS, 2)


def test_a_damaged_traces_chunk_is_recomputed(sweep_dir, tmp_path, capsys):
    out = tmp_path / "resumed"
    shutil.copytree(sweep_dir, out)
    (out / "chunks" / "traces-00001.parquet").write_bytes(b"PAR1 not really")
    assert main(TINY + ["--out", str(out)]) == 0
    assert "chunk 1 is damaged (its traces file cannot be read" in capsys.readouterr().err
    for name in ("traces.parquet", "instances.parquet"):
        assert (out / name).read_bytes() == (sweep_dir / name).read_bytes()


def test_explore_rebuilds_the_page_from_parquet_alone(sweep_dir, tmp_path, capsys):
    out = tmp_path / "copy"
    out.mkdir()
    shutil.copy(sweep_dir / "instances.parquet", out)                # no cells, traces or run.json
    assert main(["explore", str(out)]) == 0
    assert "4 cells, 8 instances, no traces" in capsys.readouterr().out
    data, _ = page_parts(out / "explore.html")
    assert data["cells"]["data"]["n"] == [2, 2, 2, 2] and data["traces"] is None
    shutil.copy(sweep_dir / "traces.parquet", out)
    assert main(["explore", str(out), "--out", str(tmp_path / "page.html")]) == 0
    assert "traces of 8" in capsys.readouterr().out
    assert page_parts(tmp_path / "page.html")[0]["traces"]["steps"] == STEPS


def test_explore_refuses_another_sweeps_traces(sweep_dir, tmp_path, capsys):
    out = tmp_path / "mixed"
    shutil.copytree(sweep_dir, out, ignore=shutil.ignore_patterns("chunks", "explore.html"))
    run = json.loads((out / "run.json").read_text())
    run["config"]["seed"] = 7                                   # run.json of another sweep
    (out / "run.json").write_text(json.dumps(run))
    assert main(["explore", str(out)]) == 2
    assert "traces.parquet is another sweep's" in capsys.readouterr().err
    assert not (out / "explore.html").exists()


@pytest.mark.parametrize("setup, message", [
    (lambda d: d / "absent", "is not a directory"),
    (lambda d: d, "has no instances.parquet"),
    (lambda d: (d / "instances.parquet").write_bytes(b"garbage") and d, "cannot read"),
])
def test_explore_bad_input_is_one_line_exit_2(tmp_path, capsys, setup, message):
    assert main(["explore", str(setup(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("cmsweep: error: ")


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium; "
                                             ".ci/run installs it)")
def test_page_in_headless_chromium(sweep_dir):
    """Opens the file from disk: four maps drawn, a tooltip on hover, a click shows the cell's two
    ICs with their trajectories and commands, the menu redraws the fourth map; the decoded traces
    are the file's; no console error and no request but the file itself."""
    from playwright.sync_api import sync_playwright

    data, _ = page_parts(sweep_dir / "explore.html")
    url = (sweep_dir / "explore.html").resolve().as_uri()
    requests, errors = [], []
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True,
                                                    args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 900})
        try:
            ctx.on("request", lambda r: requests.append(r.url))
            page = ctx.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_selector("#maps[data-ready='1']", state="attached", timeout=60_000)
            for k in range(4):
                assert page.locator(f"#map-{k} g.mark-rect path[aria-label^='cell ']").count() == 4
            assert page.locator("#map-3").get_attribute("data-column") == "mean_lyap_max"

            rect = page.locator("#map-0 path[aria-label^='cell 3:']")
            assert rect.count() == 1
            rect.hover()
            tooltip = page.locator("#vg-tooltip-element")
            tooltip.wait_for(state="visible", timeout=10_000)
            assert "p_ordered" in tooltip.inner_text() and "mean_lyap_true" in tooltip.inner_text()

            rect.click()
            page.wait_for_selector("#cell[data-ready='3']", state="attached", timeout=60_000)
            title = page.locator("#cell-title").inner_text()
            assert title.startswith("cell 3: a = 1.6, ε1 = ε2 = 0.3") and title.endswith("2 initial conditions")
            assert page.locator("#instances tbody tr").count() == 2
            cards = page.locator(".ic-card")
            assert cards.count() == 2
            for k in range(2):
                assert cards.nth(k).locator("g.trajectory_marks line").count() == STEPS - 1     # the trajectory
                assert cards.nth(k).locator("g.clusters_marks path").count() == trace_files.U_OUT_STEPS
                assert cards.nth(k).locator("pre.run").inner_text() == fill(data["commands"]["run"], data, 3, k)

            decoded = page.evaluate("cmsweepExplorer.cellTraces(3)"
                                    ".then(t => t.map(r => [Array.from(r.x), Array.from(r.y)]))")
            tr = trace_files.read(sweep_dir)
            for k, (x, y) in enumerate(decoded):
                for d, got in enumerate((x, y)):
                    want = tr["xy"][6 + k, :, d]
                    assert np.abs(np.array(got) - want).max() <= np.ptp(want) / 508 * 1.001 + 1e-7

            page.select_option("#select-fourth-map", "mean_lyap_true")
            cells = "#map-3[data-column='mean_lyap_true'] g.mark-rect path[aria-label^='cell ']"
            page.wait_for_selector(cells, state="attached")
            assert page.locator(cells).count() == 4
        finally:
            ctx.close()
    assert errors == []
    assert requests and set(requests) == {url}, f"requests beyond the file: {sorted(set(requests) - {url})}"


def test_no_explore_writes_no_page_and_explore_builds_the_same_page_later(sweep_dir, tmp_path, capsys):
    out = tmp_path / "quiet"
    assert main(TINY + ["--chunk", "3", "--no-explore", "--out", str(out)]) == 0
    assert "explore.html" not in capsys.readouterr().out and not (out / "explore.html").exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "instances.parquet"), pd.read_parquet(sweep_dir / "instances.parquet"))
    assert main(["explore", str(out)]) == 0
    assert page_parts(out / "explore.html")[0]["cells"] == page_parts(sweep_dir / "explore.html")[0]["cells"]


def test_a_body_axis_is_a_parameter_of_the_page(tmp_path, monkeypatch):
    """A swept body quantity is an axis of the maps and a flag of the page's run line, which
    reproduces the stored trace; the reading goes into the line too."""
    out = tmp_path / "body"
    assert main(["grid", "--a", "1.5", "--eps", "0.1", "--body.damping", "0.15,0.3", "--reading", "older",
                 "--ics", "1", "--steps", str(STEPS), "--quiet", "--backend", "mujoco", "--out", str(out)]) == 0
    data, _ = page_parts(out / "explore.html")
    assert [a["key"] for a in data["axes"]][:1] == ["body.damping"] and "body.damping" in data["params"]
    row = data["cells"]["data"]["body.damping"].index(0.3)
    cmd = fill(data["commands"]["run"], data, row, 0)
    assert "--body.damping 0.3" in cmd and "--reading older" in cmd
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(cmd)[3:] + ["--no-plot"]) == 0
    run = pd.read_parquet(next(tmp_path.glob("*.parquet")))
    tr = trace_files.read(out)
    np.testing.assert_array_equal(run[["x", "y"]].to_numpy().astype(np.float32), tr["xy"][row])
