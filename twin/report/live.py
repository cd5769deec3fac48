"""A run as it happens, in the field's viewers (``twin bench --viewer rerun``,
``--igtl PORT``): observers of the runner (``twin.bench.runner.FrameObserver``).

- Rerun (rerun-sdk, the ``viewer`` extra): each frameset's images, the
  detected markers, the estimated and true tool poses and tooltips in 3D (in
  the depth lens frame, metres) and the TRE and TOE time series, to an
  ``.rrd`` file or live to a running viewer (``rerun``) at its address. The
  project opens no port for it: it connects to the viewer.
- OpenIGTLink (pyigtl, the ``igtl`` extra): every tracked pose as a TRANSFORM
  message in millimetres, device ``<tracker>``, its lens frame L, as PLUS
  serves a tracker to 3D Slicer; on the loopback address unless a network
  interface is named (the server: ``twin.report.igtl``).
"""

from __future__ import annotations

import numpy as np

MM = 1e3


def _angle_deg(R_est: np.ndarray, R_gt: np.ndarray) -> float:
    c = (np.trace(R_est @ R_gt.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class RerunView:
    """Logs a run to Rerun: ``path`` an .rrd file, or ``url`` a viewer to stream to."""

    def __init__(self, path: str | None = None, url: str | None = None, name: str = "twin") -> None:
        try:
            import rerun as rr
        except ImportError:
            raise ImportError('--viewer rerun needs rerun-sdk: pip install ".[viewer]"') from None
        self.rr = rr
        rr.init(name, spawn=False)
        if path:
            rr.save(path)
        else:
            rr.connect_grpc(url) if url else rr.connect_grpc()
        rr.log("world", rr.ViewCoordinates.RDF, static=True)  # OpenCV: x right, y down, z forward
        self._logged: set[tuple[int, float]] = set()

    def frame(self, frames, record) -> None:
        rr, e, gt = self.rr, record.estimate, record.gt
        rr.set_time("frame", sequence=int(frames.index))
        rr.set_time("time", duration=float(frames.timestamp))
        key = (int(frames.index), float(frames.timestamp))
        if key not in self._logged:  # a frameset's images once, whichever tracker comes first
            self._logged.add(key)
            for s in frames.streams:
                image = frames.image(s)
                if s == "depth":
                    rr.log(f"camera/{s}", rr.DepthImage(image, meter=1.0 / frames.depth_scale))
                else:  # JPEG: a run's frames stay a few MB, not hundreds
                    rr.log(f"camera/{s}", rr.Image(image).compress(jpeg_quality=85))
        T_d_L = frames.T_depth_stream.get(e.stream, np.eye(4))
        base = f"world/{record.tracker}"
        T_gt = T_d_L @ gt.T_L_T
        rr.log(f"{base}/gt", rr.Transform3D(translation=T_gt[:3, 3], mat3x3=T_gt[:3, :3]))
        rr.log(f"{base}/gt_tip", rr.Points3D([T_d_L[:3, :3] @ gt.tip_L + T_d_L[:3, 3]]))
        if e.image_points is not None:
            pts = np.asarray(e.image_points, float)
            pts = pts[np.isfinite(pts).all(axis=1)]
            rr.log(f"camera/{e.stream}/{record.tracker}", rr.Points2D(pts, radii=3.0))
        if not e.detected:
            rr.log(f"{base}/est", rr.Clear(recursive=False))
            return
        T_est = T_d_L @ e.T_L_T
        rr.log(f"{base}/est", rr.Transform3D(translation=T_est[:3, 3], mat3x3=T_est[:3, :3]))
        tip = e.tip_L(record.model)
        rr.log(f"{base}/tip", rr.Points3D([T_d_L[:3, :3] @ tip + T_d_L[:3, 3]]))
        if np.isfinite(gt.tip_L).all():
            rr.log(f"errors/{record.tracker}/tre_mm",
                   rr.Scalars(float(np.linalg.norm(tip - gt.tip_L) * MM)))  # fmt: skip
            rr.log(f"errors/{record.tracker}/toe_deg",
                   rr.Scalars(_angle_deg(e.T_L_T[:3, :3], gt.T_L_T[:3, :3])))  # fmt: skip

    def close(self) -> None:
        self.rr.disconnect()
