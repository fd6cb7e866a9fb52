"""One run's output folder: the writers a run feeds, and the swap that makes a re-run
replace ``DIR/<name>/`` whole.

Everything is written into ``DIR/.<name>.partial-<pid>/`` first; :meth:`Recorder.finish`
closes the files (marking what did not complete), writes ``metrics.json`` and renames the
folder into place. ``DIR/<name>/`` is therefore always one run's files, never a mixture; a
process killed outright leaves only the hidden partial folder. The caller runs it under
:func:`tdo_mj.base.interrupt.deferred`, so a Ctrl-C never lands inside a writer.
"""

import errno
import json
import shutil
from pathlib import Path

from tdo_mj.base import defaults as D
from tdo_mj.base import provenance
from tdo_mj.base.atomic import MIN_FREE_BYTES, Folder
from tdo_mj.base.errors import UserError
from tdo_mj.core.record.geometry import shapes
from tdo_mj.core.record.mcapio import McapTraceWriter
from tdo_mj.core.record.rrdio import RrdScenarioWriter
from tdo_mj.core.scenario import Scenario
from tdo_mj.core.trace import Trace
from tdo_mj.parts.plants.mujoco_plant import MujocoPlant


def header(sc: Scenario) -> dict[str, str]:
    """out: what every recording of ``sc`` carries about its origin (strings): the scenario,
    the versions (``*_version``, ``platform``) and ``fingerprint``, the machine's whole
    :func:`tdo_mj.base.provenance.fingerprint` as JSON (a loaded trace's ``meta["fingerprint"]``
    gives it back as a dict)."""
    fp = provenance.fingerprint()
    return {"scenario": sc.name, "kind": sc.kind, "seed": str(sc.seed), "L": repr(sc.L),
            "backend": sc.plant.backend, "controller": sc.controller.kind,
            "scenario_file": str(sc.path or ""), "scenario_yaml": sc.source,
            "tdo_mj_version": fp["tdo_mj"], "mujoco_version": fp["mujoco"],
            "numpy_version": fp["numpy"], "python_version": fp["python"],
            "platform": fp["os"], "fingerprint": provenance.as_json(fp)}


class Recorder:
    """in: a scenario and an output folder.  out: ``DIR/<name>/{<name>.rrd, <variant>.mcap,
    metrics.json}``. Is the runner's sink (``begin``/``write``/``end`` per variant) and keeps
    each variant's trace in :attr:`traces` from its first tick (for a partial metrics.json)."""

    def __init__(self, sc: Scenario, out: str | Path, rrd: bool = True, mcap: bool = True,
                 pose_rate: float = D.POSE_RATE, decimate: int = 1):
        self.folder = Folder(Path(out) / sc.name)  # sweeps dead runs' leftovers too
        self.final, self.tmp = self.folder.final, self.folder.tmp
        self.header = header(sc)
        draw = MujocoPlant(sc.plant.model)  # its own MjData, for forward kinematics only
        self._shapes = shapes(draw.model)
        self._poses = draw.body_poses
        self.pose_every = max(1, round(sc.control.rate / pose_rate)) if pose_rate > 0 else 1 << 62
        self.decimate, self.mcap = decimate, mcap
        self.rrd = (RrdScenarioWriter(self.tmp / f"{sc.name}.rrd", self.header,
                                      [v.name for v in sc.variants], self._shapes, self._poses,
                                      self.pose_every) if rrd else None)
        self._m: McapTraceWriter | None = None
        self.traces: dict[str, Trace] = {}

    def begin(self, tr: Trace) -> None:
        self.traces[tr.variant] = tr
        self._last = tr
        if self.mcap:
            self._m = McapTraceWriter(self.tmp / f"{tr.variant}.mcap", self.header,
                                      self._shapes, self._poses, self.decimate, self.pose_every)
            self._m.begin(tr)
        if self.rrd:
            self.rrd.begin(tr)

    def write(self, tr: Trace, k0: int, k1: int) -> None:
        # stop before a writer meets a full disk (Rerun's flush then waits for ever)
        free = shutil.disk_usage(self.tmp).free
        if free < MIN_FREE_BYTES:
            raise OSError(errno.ENOSPC, f"{free // 1024} kB left on the device, "
                          f"{MIN_FREE_BYTES // 2**20} MB needed to go on", str(self.final))
        if self._m:
            self._m.write(tr, k0, k1)
        if self.rrd:
            self.rrd.write(tr, k0, k1)

    def end(self, tr: Trace) -> None:
        if self._m:
            self._m.end(tr)
            self._m = None
        if self.rrd:
            self.rrd.end(tr)

    def abort(self) -> None:
        """Close the writers and remove the partial folder: a run that failed leaves the
        previous good output in place."""
        for close in (lambda: self._m and self._m.end(self._last),
                      lambda: self.rrd and self.rrd.close()):
            try:
                close()
            except Exception:  # the folder goes anyway
                pass
        self.folder.abort()

    def finish(self, doc: dict | None) -> Path:
        """Close everything, write ``metrics.json`` (when given) and move the folder into
        place.  out: the final folder."""
        try:
            if self.rrd:
                self.rrd.close()
            if doc is not None:
                (self.tmp / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
            self.folder.commit()
        except OSError as e:  # a full disk at the end: one line, the previous output stays
            self.abort()
            raise UserError(f"{e.filename or self.final}: cannot write "
                            f"({e.strerror or e})") from None
        self.replaced = self.folder.replaced
        return self.final
