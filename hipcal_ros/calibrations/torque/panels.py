"""Monitor panel of the torque node: the latest orbit's main coefficients (mas/s², solar terms
at 1 AU), moments, rms residual and quality."""
from __future__ import annotations

from ...blocks import TorqueCalibration
from ...mission.constants import MAS_RAD
from ...monitor.registry import Row, panel
from ...topics import TORQUE_CALIBRATION

Q = TorqueCalibration
QUALITY_BITS = {Q.QUALITY_CUT_SHORT: "cut short", Q.QUALITY_FEW_SAMPLES: "few samples",
                Q.QUALITY_MISSING_INPUT: "coarse OBT->UTC", Q.QUALITY_NO_DATA: "no data",
                Q.QUALITY_UNDETERMINED: "undetermined terms",
                Q.QUALITY_SUN_POINTING: "sun-pointing",
                Q.QUALITY_ILL_CONDITIONED: "ill-conditioned", Q.QUALITY_NAN_RATES: "NaN rates"}
SHOWN = ("x:sin1", "y:cos1", "z:sin3", "x:const", "y:const", "z:const")


def quality_text(bits: int) -> str:
    names = [name for bit, name in QUALITY_BITS.items() if bits & bit]
    return ", ".join(names) if names else "nominal"


@panel(TORQUE_CALIBRATION, title="torque calibration", node="torque")
def torque_rows(msg) -> list[Row]:
    terms = list(msg.term)
    rows = [Row("orbit", int(msg.orbit), series=False)]
    for t in SHOWN:
        if t in terms:
            k = terms.index(t)
            rows.append(Row(t, float(msg.value_rad_s2[k]) / MAS_RAD, "mas/s²",
                            sigma=float(msg.sigma_rad_s2[k]) / MAS_RAD, fmt=".3f"))
    rows += [Row("m_y", float(msg.magnetic_moment_am2[1]), "A m²", fmt=".3f"),
             Row("m_z", float(msg.magnetic_moment_am2[2]), "A m²", fmt=".3f"),
             Row("rms residual", float(msg.rms_residual_rad_s2) / MAS_RAD, "mas/s²", fmt=".3f"),
             Row("frames used", int(msg.n_used), series=False),
             Row("quality", quality_text(int(msg.quality)), series=False),
             Row("revision", int(msg.revision), series=False)]
    return rows
