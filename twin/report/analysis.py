"""From a run folder's ``frames.csv`` to ``results.json``: every metric per
tracker, per configuration and overall, THD for the dynamic phase, predicted
TRE, the statistics and the GT uncertainty.  Schema: ``docs/scenarios.md``
("results.json"); SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.camera_spec import load_camera_spec
from twin.metrics.gum import distinguishable, gt_uncertainty
from twin.metrics.orientation import toe_checked
from twin.metrics.registration import fle_parts, predicted_tre, ray_residuals, tre_checked
from twin.metrics.results import across_configurations, json_safe, metric_summary, static_result
from twin.metrics.statistics import kruskal, pairwise
from twin.metrics.trajectory import PATH_SPACING, thd, thd_interval, tracking_lag
from twin.output import replacing_file, write_json
from twin.results import SCHEMA, Results
from twin.run_folder import (
    GT_POSE,
    N_MARKERS,
    POSE,
    RunInfo,
    TrackerEntry,
    check_recorded,
    pose_from_values,
    read_frames,
    read_programmed_path,
    read_run,
)
from twin.run_writer import write_tum
from twin.tools import ToolModel


def _columns(cols: dict, mask: np.ndarray, names) -> np.ndarray:
    return np.column_stack([cols[n][mask] for n in names])


def _fle_split(samples: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """RMS of the random and systematic parts of FLE over the configurations (m)."""
    if not samples:
        return {}
    random = np.concatenate([r.reshape(-1, 3) for _, r in samples])
    systematic = np.concatenate([s for s, _ in samples])

    def rms(e: np.ndarray) -> float | None:
        sq = np.sum(e * e, axis=1)
        sq = sq[np.isfinite(sq)]
        return float(np.sqrt(sq.mean())) if sq.size else None

    return {
        "fle_random": {"unit": "m", "rms": rms(random),
                       "what": "marker errors about each marker's mean in its configuration"},
        "fle_systematic": {"unit": "m", "rms": rms(systematic),
                           "what": "each marker's mean error in its configuration"},
    }  # fmt: skip


def _camera_matrix(meta: RunInfo, tracker: str, result: dict) -> np.ndarray:
    """K of the tracker's stream: as the run recorded it, else its camera's default mode."""
    intr = meta.intrinsics.get(tracker)
    if intr:
        return np.array([[intr["fx"], 0, intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1.0]])
    return load_camera_spec(meta.camera).mode(result["stream"]).intrinsics.K


def _ray_errors(
    cols: dict, mask: np.ndarray, model: ToolGeometry, est: np.ndarray, gt: np.ndarray,
    K: np.ndarray,
) -> dict[str, np.ndarray]:  # fmt: skip
    """FLE_mm and FRE_mm per frame of a monocular method (docs/metrics.md): the distance
    of the true (GT pose) and of the fitted (estimated pose) marker centres from the
    rays through the detected centres; {} where the method measures markers in 3D."""
    if not len(model.markers) or _markers(cols, mask) is not None:
        return {}
    uv = _per_marker(cols, mask, ("uv{i}_u", "uv{i}_v"))[:, : len(model.markers)]
    if not np.isfinite(uv).any():
        return {}
    return {"fle_mm": ray_residuals(gt, uv, model.markers, K),
            "fre_mm": ray_residuals(est, uv, model.markers, K)}  # fmt: skip


def _per_marker(cols: dict, mask: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(frames, N_MARKERS, len(names)) of the marker columns ``names`` ("p{i}_x", ...)."""
    return np.stack(
        [_columns(cols, mask, [n.format(i=i) for n in names]) for i in range(N_MARKERS)], axis=1
    )


def _markers(cols: dict, mask: np.ndarray) -> np.ndarray | None:
    p = _per_marker(cols, mask, ("p{i}_x", "p{i}_y", "p{i}_z"))
    return p if np.isfinite(p).any() else None


def _fle_px(cols: dict, mask: np.ndarray) -> np.ndarray | None:
    """Image-space FLE per frame (docs/metrics.md): RMS of detected - projected true centre, px."""
    uv = _per_marker(cols, mask, ("uv{i}_u", "uv{i}_v"))
    gt = _per_marker(cols, mask, ("gt_uv{i}_u", "gt_uv{i}_v"))
    if not np.isfinite(uv).any():
        return None
    sq = np.sum((uv - gt) ** 2, axis=2)
    n = np.isfinite(sq).sum(axis=1)
    with np.errstate(invalid="ignore"):
        return np.where(n > 0, np.sqrt(np.nansum(sq, axis=1) / np.maximum(n, 1)), np.nan)


@dataclass(frozen=True)
class ToolGeometry:
    """What the analysis needs of a tracker's tool: its tooltip (3,) and markers (N, 3)
    in T, m."""

    tip: np.ndarray
    markers: np.ndarray


def _model(info: TrackerEntry) -> ToolGeometry:
    """The tool's geometry as the run recorded it, else (a run from before it did) the
    registered tool's."""
    if info.tip is not None and info.markers is not None:
        return ToolGeometry(info.tip, info.markers)
    model = ToolModel.named(info.tool)
    return ToolGeometry(model.tip, model.markers)


def analyse(run_dir: Path) -> dict:
    """Compute results.json for a run folder (also after an interrupted run)."""
    run_dir = Path(run_dir)
    meta = read_run(run_dir)
    cols = read_frames(run_dir)  # RunFolderError before anything is written
    check_recorded(meta, cols, run_dir)
    out: dict = {
        "schema": SCHEMA,
        "units": "SI: m, rad, s; image residuals px",
        "scenario": meta.scenario,
        "seed": meta.seed,
        "trackers": {},
    }
    static_norms: dict[str, np.ndarray] = {}
    config_means: dict[str, np.ndarray] = {}
    every = np.ones(len(cols["t"]), bool)
    # every row's estimated and true pose, once: each phase, file and table takes its rows
    est_all, gt_all = (pose_from_values(_columns(cols, every, c)) for c in (POSE, GT_POSE))
    for name, info in meta.trackers.items():
        model = _model(info)
        mine = cols["tracker"] == name
        if not mine.any():
            continue
        result: dict = {"tool": info.tool, "stream": str(cols["stream"][mine][0])}
        static = mine & (cols["phase"] == "static")
        if static.any():
            per_config, results, image_fle, ray_errors, fle_samples = {}, [], [], {}, []
            for c in dict.fromkeys(cols["config"][static]):
                m = static & (cols["config"] == c)
                est, gt = est_all[m], gt_all[m]
                measured = _markers(cols, m)
                r = static_result(
                    c,
                    est,
                    gt,
                    model.tip,
                    model.markers if measured is not None else None,
                    measured,
                    fre_m=cols["fre"][m] if np.isfinite(cols["fre"][m]).any() else None,
                    reprojection_px=cols["reproj_px"][m]
                    if np.isfinite(cols["reproj_px"][m]).any()
                    else None,
                )
                results.append(r)
                per_config[c] = r.to_dict()
                if measured is not None and r.detected.any():
                    ok = r.detected & np.isfinite(gt[:, 0, 0])
                    fle_samples.append(fle_parts(measured[ok], gt[ok], model.markers))
                fle_px = _fle_px(cols, m)
                if fle_px is not None:
                    fle_px = np.where(r.detected, fle_px, np.nan)
                    image_fle.append(fle_px)
                per_config[c]["fle_px"] = metric_summary(fle_px, "px")
                rays = _ray_errors(cols, m, model, est, gt, _camera_matrix(meta, name, result))
                for key, values in rays.items():
                    per_config[c][key] = metric_summary(values, "m")
                    ray_errors.setdefault(key, []).append(values)
                per_config[c]["failures"] = _reasons(cols["reason"][m])
            overall = across_configurations(results)
            overall["fle_px"] = metric_summary(
                np.concatenate(image_fle) if image_fle else None, "px"
            )
            for key, values in ray_errors.items():
                overall[key] = metric_summary(np.concatenate(values), "m")
            overall.update(_fle_split(fle_samples))
            random = overall.get("fle_random", {}).get("rms")
            overall["predicted_tre"] = (
                {
                    "unit": "m",
                    "value": predicted_tre(model.markers, model.tip, random),
                    "from": "Fitzpatrick et al. 1998 eq. 46, with the random part of the "
                    "measured FLE (each marker's error about its mean in its configuration); "
                    "the systematic part is fle_systematic",
                }
                if random is not None and len(model.markers) >= 3
                else {
                    "unit": "m",
                    "value": None,
                    "reason": "FLE is not measured in 3D by this method",
                }
            )
            groups = {r.name: np.linalg.norm(r.tre, axis=1) for r in results}
            overall["kruskal_tre"] = kruskal(groups, unit="frame").to_dict()
            overall["kruskal_toe"] = kruskal(
                {r.name: r.toe_angle for r in results}, unit="frame"
            ).to_dict()
            result["static"] = {"configurations": per_config, "overall": overall}
            static_norms[name] = np.concatenate(list(groups.values()))
            config_means[name] = np.array(
                [np.nanmean(g) if np.isfinite(g).any() else np.nan for g in groups.values()]
            )
            _export_tum(run_dir, name, "static", cols["t"][static], est_all[static],
                        gt_all[static], model.tip)  # fmt: skip
        dynamic = mine & (cols["phase"] == "dynamic")
        if dynamic.any():
            tips = _columns(cols, dynamic, ["tip_x", "tip_y", "tip_z"])
            detected = np.isfinite(tips).all(axis=1)
            dyn: dict = {
                "frames": int(dynamic.sum()),
                "detected": int(detected.sum()),
                "detection_rate": float(detected.mean()),
                "unit": "m",
            }
            path = read_programmed_path(run_dir, name)
            length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
            if detected.sum() >= 3 and length >= 3 * PATH_SPACING:
                r = thd(path, tips[detected])
                dyn.update(
                    thd_s=r.thd_s,
                    thd_t=r.thd_t,
                    thd_h=r.thd_h,
                    modified_hausdorff=r.modified,
                    frechet=r.frechet,
                    T_align=r.T_align,
                    icp_rms=r.icp_rms,
                    points=r.n_tracked,
                    path_points=r.n_path,
                )
                # the twin's GT tips tell the noise from the arm's deviation from the path
                gt_tips = _columns(cols, dynamic, ["gt_tip_x", "gt_tip_y", "gt_tip_z"])
                known = np.isfinite(gt_tips[detected]).all()
                interval = thd_interval(path, tips[detected], r,
                                        gt_tips[detected] if known else None)  # fmt: skip
                if interval is not None:
                    dyn["thd_ci95"] = {"thd_s": list(interval.thd_s),
                                       "thd_h": list(interval.thd_h),
                                       "noise_sd": list(interval.noise_sd),
                                       "draws": interval.draws}  # fmt: skip
            elif detected.sum() < 3:
                dyn["reason"] = "fewer than 3 tracked points"
            else:
                dyn["reason"] = "the programmed path is shorter than 3 samples: no THD"
            # the twin's GT is exact in motion too: TRE and TOE per frame, as in the static
            # phase (a hardware run has no GT in motion: THD against the programmed path only)
            est, gt = est_all[dynamic], gt_all[dynamic]
            if np.isfinite(gt[:, 0, 0]).all():
                per_frame = static_result("dynamic", est, gt, model.tip).to_dict()
                dyn.update(tre=per_frame["tre"], toe=per_frame["toe"])
                # how late the tracked tip is against the true one (a filter's delay)
                truth = _columns(cols, dynamic, ["gt_tip_x", "gt_tip_y", "gt_tip_z"])
                lag = tracking_lag(cols["t"][dynamic], tips, truth)
                if np.isfinite(lag):
                    dyn["lag"] = lag
            _export_tum(run_dir, name, "dynamic", cols["t"][dynamic], est_all[dynamic],
                        gt_all[dynamic], model.tip)  # fmt: skip
            dyn["failures"] = _reasons(cols["reason"][dynamic])
            result["dynamic"] = dyn
        # the tracker's whole run as an external tracker's log would be (every phase,
        # the run's clock, lost frames not logged): what `twin score` takes
        t_mine = cols["t"][mine]
        order = np.argsort(t_mine, kind="stable")  # the phases in the order they ran
        write_tum(run_dir / "trajectories" / f"{name}_est.tum", t_mine[order],
                  est_all[mine][order], run_dir)  # fmt: skip
        ms = cols["track_ms"][mine]  # none for a scored external log
        result["track_ms_median"] = float(np.nanmedian(ms)) if np.isfinite(ms).any() else None
        out["trackers"][name] = result

    gt_cfg = meta.gt
    u = gt_uncertainty(
        s=np.asarray(gt_cfg.get("s", (0.225e-3, 0.240e-3, 0.195e-3))),
        u_ref=gt_cfg.get("u_ref", 0.0),
        k=gt_cfg.get("k", "2"),
        n=gt_cfg.get("n") or None,
    )
    out["gt_uncertainty"] = u.to_dict()
    comparisons = {
        "frame": [r.to_dict() for r in pairwise(static_norms, unit="frame")],
        "configuration": [r.to_dict() for r in pairwise(config_means, unit="configuration")],
    }
    names = list(static_norms)
    flags = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ma, mb = _finite_mean(static_norms[a]), _finite_mean(static_norms[b])
            both = ma is not None and mb is not None  # a tracker that never detected: None
            flags.append(
                {
                    "trackers": [a, b],
                    "difference": float(abs(ma - mb)) if both else None,
                    "distinguishable": distinguishable(ma, mb, u.U_3d) if both else None,
                }
            )
    out["comparisons"] = {"tre_norm": comparisons, "distinguishable_given_U3d": flags}
    out = json_safe(out)
    write_json(run_dir / "results.json", out, run_dir, allow_nan=False)
    write_metrics_csv(run_dir, Results.from_dict(out, str(run_dir / "results.json")))
    tips = {name: _model(info).tip for name, info in meta.trackers.items()}
    write_errors_csv(run_dir, cols, est_all, gt_all, tips)
    return out


#: errors.csv's columns: each frame's error against its GT (m and rad, as frames.csv).
ERRORS_COLUMNS = ("tracker", "phase", "config", "frame", "t", "detected",
                  "tre_x", "tre_y", "tre_z", "tre", "toe")  # fmt: skip


def write_errors_csv(
    run_dir: Path, cols: dict[str, np.ndarray], est: np.ndarray, gt: np.ndarray, tips: dict
) -> Path:
    """``errors.csv``: a row per row of frames.csv (``cols``, its poses ``est`` and
    ``gt``) with that frame's TRE at the tooltip (signed components and norm, m, lens
    frame) and TOE (geodesic angle, rad); empty where the tracker found no pose or the
    frame has no GT (a hardware run's motion)."""
    import csv

    n = len(cols["tracker"])
    e, angle = np.full((n, 3), np.nan), np.full(n, np.nan)
    for name, tip in tips.items():
        m = cols["tracker"] == name
        if m.any():
            e[m] = tre_checked(est[m], gt[m], np.asarray(tip, float))
            angle[m] = toe_checked(est[m], gt[m])[1]
    path = run_dir / "errors.csv"
    with replacing_file(path, run_dir, newline="") as f:
        w = csv.writer(f)
        w.writerow(ERRORS_COLUMNS)
        for i in range(n):
            values = [*e[i], np.linalg.norm(e[i]), angle[i]]
            w.writerow([cols["tracker"][i], cols["phase"][i], cols["config"][i],
                        int(cols["frame"][i]), f"{cols['t'][i]:.6f}", int(cols["detected"][i]),
                        *("" if not np.isfinite(v) else f"{v:.9g}" for v in values)])  # fmt: skip
    return path


#: metrics.csv's columns (Results.metric_rows: one row per metric cell).
METRICS_COLUMNS = ("tracker", "phase", "configuration", "metric", "value", "ci_low", "ci_high",
                   "n", "unit")  # fmt: skip


def write_metrics_csv(run_dir: Path, results: Results) -> Path:
    """``metrics.csv``: results.json as a tidy table, a row per tracker, phase,
    configuration and metric (what pandas, R or a spreadsheet read in one line)."""
    import csv

    path = run_dir / "metrics.csv"
    with replacing_file(path, run_dir, newline="") as f:
        w = csv.DictWriter(f, METRICS_COLUMNS)
        w.writeheader()
        for row in results.metric_rows():
            w.writerow({k: ("" if isinstance(v, float) and not np.isfinite(v) else
                            "" if v is None else v) for k, v in row.items()})  # fmt: skip
    return path


def _finite_mean(values) -> float | None:
    """The mean of the finite values (m), None when there are none."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


def _export_tum(
    run_dir: Path, name: str, phase: str, t: np.ndarray, est: np.ndarray, gt: np.ndarray,
    tip: np.ndarray,
) -> None:  # fmt: skip
    """For evo, in the lens frame L of the tracker's stream: ``<tracker>_<phase>_{est,gt}.tum``
    hold the tool frame T (its origin and axes), ``<tracker>_<phase>_tip_{est,gt}.tum`` the
    tooltip with T's axes, so that ``evo_ape tum GT EST -r trans_part`` on them is the TRE
    (``tip`` in T, m, placed by each pose as the TRE places it; ``t`` s, the poses
    (N, 4, 4))."""
    for suffix, given in (("est", est), ("gt", gt)):
        poses = given.copy()
        write_tum(run_dir / "trajectories" / f"{name}_{phase}_{suffix}.tum", t, poses, run_dir)
        poses[:, :3, 3] = poses[:, :3, :3] @ tip + poses[:, :3, 3]
        write_tum(run_dir / "trajectories" / f"{name}_{phase}_tip_{suffix}.tum", t, poses, run_dir)


def _reasons(reasons: np.ndarray) -> dict[str, int]:
    """Counts of the reasons of the frames without a pose."""
    out: dict[str, int] = {}
    for r in reasons:
        if r:
            out[str(r)] = out.get(str(r), 0) + 1
    return out
