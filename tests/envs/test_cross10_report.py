"""Report counts, means and Wilson intervals against hand-computed values."""

import json

import pytest

from lerobot_skelwam.envs.cross10_report import build_report, read_results, wilson_interval, write_report


def test_wilson_interval_matches_hand_computation():
    # 7 of 10, z = 1.96: centre (0.7 + 0.19208) / 1.38415 = 0.64450, half 1.96 * 0.17493 / 1.38415 = 0.24771
    low, high = wilson_interval(7, 10)
    assert low == pytest.approx(0.39679, abs=2e-4) and high == pytest.approx(0.89221, abs=2e-4)
    low, high = wilson_interval(0, 10)  # 0 of 10: upper bound z^2 / (n + z^2) = 3.8415 / 13.8415
    assert low == 0.0 and high == pytest.approx(0.27753, abs=2e-4)
    for n in range(1, 40):  # the interval always contains the estimate exactly (plots use p - low >= 0)
        for k in (0, n // 3, n):
            low, high = wilson_interval(k, n)
            assert low <= k / n <= high


def test_wilson_interval_is_scipys():
    from scipy.stats import binomtest

    for n in (1, 7, 10, 20, 50, 100):
        for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
            ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
            assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9), (k, n)


def _write(tmp_path, records):
    path = tmp_path / "results.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in records) + "\n")
    return path


def test_report_counts_means_groups_and_suites(tmp_path):
    records = []
    # ur5e: cross_spatial_0 trials 0..9, 7 successes; jaka_mini2: 3 of 10 on cross_goal_8; panda source 10/10
    records += [{"method": "m", "robot": "ur5e", "task": "cross_spatial_0", "trial": j, "success": j < 7} for j in range(10)]
    records += [{"method": "m", "robot": "jaka_mini2", "task": "cross_goal_8", "trial": j, "success": j < 3, "slowdown": 1.0 + j / 10}
                for j in range(10)]
    records += [{"method": "m", "robot": "panda", "task": "cross_goal_8", "trial": j, "success": True} for j in range(10)]
    records.append({"method": "m", "robot": "ur5e", "task": "cross_spatial_0", "trial": 9, "success": True})  # rerun wins
    report = build_report(read_results(_write(tmp_path, records)))["m"]
    assert report["targets"]["ur5e"]["successes"] == 8 and report["targets"]["ur5e"]["episodes"] == 10
    assert report["targets"]["jaka_mini2"]["success"] == pytest.approx(30.0)
    assert report["mean_over_targets"] == pytest.approx(55.0)  # (80 + 30) / 2, the source excluded
    assert report["groups"]["industrial"] == pytest.approx(55.0) and report["groups"]["redundant"] is None
    assert report["source"]["success"] == pytest.approx(100.0)
    spatial = report["suites"]["cross_spatial"]
    assert (spatial["successes"], spatial["episodes"]) == (8, 10)
    low, high = wilson_interval(8, 10)
    assert spatial["wilson95"] == pytest.approx([100 * low, 100 * high])
    assert report["suites"]["cross_goal"]["episodes"] == 10  # the Panda's episodes are not pooled with targets
    assert report["matrix"]["jaka_mini2|cross_goal_8"] == pytest.approx(30.0)
    assert report["slowdown"] == {"jaka_mini2": pytest.approx(1.45)}  # only records that carry one


def test_write_report_produces_json_markdown_and_pictures(tmp_path):
    records = [{"method": "skelwam", "robot": "ur5e", "task": "cross_object_2", "trial": j, "success": j % 2 == 0} for j in range(4)]
    out = tmp_path / "report"
    write_report(_write(tmp_path, records), out)
    assert json.loads((out / "report.json").read_text())["skelwam"]["targets"]["ur5e"]["success"] == 50.0
    assert "Universal Robots UR5e" in (out / "report.md").read_text()
    assert (out / "suites.png").stat().st_size > 0 and (out / "heatmap_skelwam.png").stat().st_size > 0


def test_malformed_results_name_the_line(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"method": "m", "robot": "ur5e"}\n')
    with pytest.raises(ValueError, match="bad.jsonl:1"):
        read_results(path)


def test_suites_and_cells_not_evaluated_are_marked_so_never_drawn_as_zero(tmp_path):
    """One suite evaluated (at 0% success): its bar is drawn at 0, the other three suites say "not
    evaluated", and so does every target x task cell of the heatmap that has no episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lerobot_skelwam.envs.cross10_report import NOT_EVALUATED, draw_success_matrix, suites_figure

    records = [{"method": "skelwam", "robot": "ur5e", "task": "cross_object_2", "trial": j, "success": False} for j in range(4)]
    report = build_report(read_results(_write(tmp_path, records)))
    ax = suites_figure(report).axes[0]
    bars = [p for p in ax.patches if p.get_height() is not None]
    assert len(bars) == 1 and bars[0].get_height() == 0.0  # the evaluated suite, at its measured 0%
    marked = sorted(round(t.get_position()[0]) for t in ax.texts if t.get_text() == NOT_EVALUATED)
    assert marked == [0, 2, 3]  # cross_spatial, cross_goal, cross_long; cross_object (1) was evaluated
    fig, ax = plt.subplots()
    draw_success_matrix(ax, [[0.0, float("nan")], [float("nan"), 50.0]], ["a", "b"], ["x", "y"])
    labels = {tuple(round(v) for v in t.get_position()): t.get_text() for t in ax.texts}
    assert labels == {(0, 0): "0", (1, 0): "not\nevaluated", (0, 1): "not\nevaluated", (1, 1): "50"}
    plt.close("all")


def test_records_are_validated_strictly_and_a_cut_off_last_line_is_recovered(tmp_path, caplog):
    from lerobot_skelwam.envs.cross10_report import repair_results

    good = {"method": "m", "robot": "ur5e", "task": "cross_goal_8", "trial": 0, "success": True}
    for bad, match in (({"success": "false"}, "success must be true or false"), ({"trial": 999}, r"trial must be an integer in \[0, 50\)"),
                       ({"trial": True}, "trial must be"), ({"robot": "r2d2"}, "unknown robot"), ({"method": "../x"}, "method name"),
                       ({"slowdown": float("nan")}, "slowdown"), ({"extra": 1}, "unknown"), ({"task": "cross_goal_99"}, "unknown LIBERO")):
        with pytest.raises(ValueError, match=match):
            read_results(_write(tmp_path, [good, {**good, **bad}]))
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(good) + "\n" + json.dumps({**good, "trial": 1})[:30])  # a run killed mid-write
    assert [r["trial"] for r in read_results(path)] == [0] and "cut-off last record" in caplog.text
    repair_results(path)
    assert path.read_text() == json.dumps(good) + "\n"
    path.write_text(json.dumps(good)[:30] + "\n" + json.dumps(good) + "\n")  # cut off inside the file: an error
    with pytest.raises(ValueError, match="results.jsonl:1"):
        read_results(path)


def test_transfer_figure_pools_a_counts_file_with_a_results_folder(tmp_path, capsys):
    """``experiments/transfer_figure.py`` takes a method's per-arm counts from a counts file and another's
    episodes from a protocol folder: the printed table and pooled row count both, and the PNG is written."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("transfer_figure", root / "experiments" / "transfer_figure.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    counts = tmp_path / "counts.json"
    counts.write_text(json.dumps({"methods": {"skelwam": {"panda": [3, 4], "ur5e": [2, 4], "kuka_iiwa14": [1, 4]}}}))
    folder = tmp_path / "eval"
    folder.mkdir()
    (folder / "results.jsonl").write_text("".join(json.dumps({"method": "diffusion", "robot": r, "task": "cross_spatial_0", "trial": t,
                                                              "success": r == "panda" or t == 0}) + "\n"
                                                  for r in ("panda", "ur5e") for t in range(4)))
    png = tmp_path / "figure.png"
    module.main(["--output", str(png), "--pool", "ur5e,kuka_iiwa14", f"{counts}:skelwam=S", f"{folder}:diffusion=D"])
    out = capsys.readouterr().out
    assert "| Franka Emika Panda | 3/4 " in out and "| 4/4 " in out
    assert "**pooled: ur5e, kuka_iiwa14** | 3/8 " in out and "| 1/4 " in out.splitlines()[-2]
    assert png.stat().st_size > 1000
    with pytest.raises(SystemExit, match="no episodes of method 'absent'"):
        module.main(["--output", str(png), f"{counts}:absent=A"])
