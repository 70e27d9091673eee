"""Settings of the fused train odometry and the vehicle's limits (ALGORITHM.md section 8).

Every field is declared once, with its unit, its range and why it has its default, in the
field's metadata; validation and the settings-file keys are derived from it. All are
physical quantities, so one file serves a 10 Hz and a 1000 Hz log.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from slipslide.errors import InputError
from slipslide.settings import check_fields, describe_fields, setting

#: Docs/fusion.md Step 3 rule 0: an axle whose count never changes while another axle's
#: counted distance grows by more than this (m) is dead (and the streaming unit warns of
#: an axle that has counted nothing while the train ran this far).
DEAD_MOVE_M = 10.0

#: Docs/fusion.md Step 3 rule 6, driven wheels under traction: half the window (s) over
#: which the accelerometer's bridge must rise and the driven wheels' counted mean speed
#: caps it.
TRACTION_HALF_S = 0.5


@dataclass(frozen=True, kw_only=True)
class FusionSettings:
    """Tunables of the fused estimator (docs/fusion.md, Inputs).

    Examples
    --------
    >>> FusionSettings().readmit_s
    1.0
    >>> FusionSettings(speed_gate_mps=-1)
    Traceback (most recent call last):
    ...
    slipslide.errors.InputError: field 'speed_gate_mps': must be > 0, got -1
    """

    jerk_rate_std_mps4: float = setting(
        1.0,
        unit="m/s^4",
        above=0.0,
        maximum=10000.0,
        doc="sigma_u of each axle's observer (ALGORITHM.md section 3)",
    )
    speed_gate_mps: float = setting(
        0.1,
        unit="m/s",
        above=0.0,
        maximum=10.0,
        doc="fixed part of the gate on an axle's speed against the train's",
    )
    speed_gate_ratio: float = setting(
        0.02,
        unit="1",
        above=0.0,
        maximum=0.5,
        doc="part of the gate proportional to speed (creep of driven wheels)",
    )
    speed_gate_pulse_s: float = setting(
        0.5,
        unit="s",
        above=0.0,
        maximum=60.0,
        doc="the gate adds one pulse distance per this time (quantisation)",
    )
    drift_time_s: float = setting(
        5.0,
        unit="s",
        above=0.0,
        maximum=600.0,
        doc="time constant of the drift mean that catches slow creep drift",
    )
    drift_gate_mps: float = setting(
        0.03,
        unit="m/s",
        above=0.0,
        maximum=10.0,
        doc="fixed part of the drift gate",
    )
    drift_gate_ratio: float = setting(
        0.005,
        unit="1",
        above=0.0,
        maximum=0.5,
        doc="part of the drift gate proportional to speed",
    )
    readmit_s: float = setting(
        1.0,
        unit="s",
        above=0.0,
        maximum=600.0,
        doc="an axle must agree this long before it is used again",
    )
    bias_time_s: float = setting(
        10.0,
        unit="s",
        above=0.0,
        maximum=100000.0,
        doc="time constant of the accelerometer bias (incl. g sin(grade))",
    )
    scale_prior_m: float = setting(
        200.0,
        unit="m",
        above=0.0,
        maximum=10000000.0,
        doc="streaming scale estimate: prior weight of scale 1, in metres",
    )
    max_scale_deviation: float = setting(
        0.02,
        unit="1",
        above=0.0,
        maximum=0.5,
        doc="a circumference scale stays within 1 +/- this",
    )
    bound_pulses: float = setting(
        2.0,
        unit="pulses",
        minimum=0.0,
        maximum=1000.0,
        doc="quantisation part of the distance bounds",
    )
    circumference_tolerance: float = setting(
        0.003,
        unit="1",
        minimum=0.0,
        maximum=0.5,
        doc="relative uncertainty of the reference wheels' circumference (bounds)",
    )
    driven_circumference_tolerance: float = setting(
        0.01,
        unit="1",
        minimum=0.0,
        maximum=0.5,
        doc="the same where the fusion has driven axles only: nothing checks their declared "
        "circumference, and powered wheels wear faster (0.2-1 % off is common)",
    )
    speed_uncertainty_mps: float = setting(
        0.05,
        unit="m/s",
        minimum=0.0,
        maximum=10.0,
        doc="speed uncertainty at the ends of a bridged span (bounds)",
    )
    accel_uncertainty_mps2: float = setting(
        0.05,
        unit="m/s^2",
        above=0.0,
        maximum=10.0,
        doc="accelerometer's acceleration uncertainty while coasting",
    )
    coast_accel_ratio: float = setting(
        0.25,
        unit="1",
        above=0.0,
        maximum=1.0,
        doc="without accelerometer: coasting uncertainty as a share of the vehicle's acceleration"
        " range (bounds)",
    )
    leak_s: float = setting(
        0.5,
        unit="s",
        minimum=0.0,
        maximum=60.0,
        doc="causal bounds: time a slip may pull the distance before it is caught",
    )
    creep_ratio: float = setting(
        0.01,
        unit="1",
        minimum=0.0,
        maximum=0.5,
        doc="bounds: while only driven axles are used, the distance may over-read by this share"
        " (their creep, seen by nothing; under braking also under-read)",
    )
    brake_creep_ratio: float = setting(
        0.01,
        unit="1",
        minimum=0.0,
        maximum=0.5,
        doc="bounds: under braking, while free-rolling axles are used, the distance may "
        "under-read by this share (a braked free-rolling wheel creeps back below the gates)",
    )
    track_time_s: float = setting(
        2.0,
        unit="s",
        above=0.0,
        maximum=600.0,
        doc="time constant of the slow train tracker an axle is tested against (events faster "
        "than this are seen even on the only reference axle)",
    )
    accel_margin_mps2: float = setting(
        0.5,
        unit="m/s^2",
        minimum=0.0,
        maximum=50.0,
        doc="an axle accelerating beyond the vehicle's limits by more than this is anomalous",
    )
    grade_accel_mps2: float = setting(
        0.4,
        unit="m/s^2",
        minimum=0.0,
        maximum=50.0,
        doc="with an accelerometer: the acceleration it predicts may pass the vehicle's "
        "limits by this (they are its traction's and brakes'; gravity on a grade adds to "
        "them: 0.4 m/s^2 is a 4 % grade)",
    )
    braking_accel_mps2: float = setting(
        0.1,
        unit="m/s^2",
        minimum=0.0,
        maximum=50.0,
        doc="the train slowing faster than this brakes, and no wheel outruns a braking "
        "train: every driven wheel outrunning the free-rolling reference or a coast for "
        "readmit_s takes over from it (but without an accelerometer on driven axles only), "
        "and without an accelerometer a bridged span is not below both its fastest wheel "
        "and the straight line between its ends",
    )
    island_s: float = setting(
        15.0,
        unit="s",
        minimum=0.0,
        maximum=3600.0,
        doc="batch, with an accelerometer: a trusted span shorter than this between two "
        "bridged ones is bridged with them (wheels passing through the train's speed in a "
        "long slip or slide; 0: off)",
    )
    anchor_s: float = setting(
        2.0,
        unit="s",
        minimum=0.0,
        maximum=60.0,
        doc="batch, with an accelerometer: a bridged span's end speeds are the median, over "
        "this long a part of the trusted span beside it, of the speeds carried to the end by "
        "the accelerometer (0: the end sample's own)",
    )
    standin_ratio: float = setting(
        0.2,
        unit="1",
        minimum=0.0,
        maximum=1.0,
        doc="while driven axles stand in for the free-rolling ones, the tracker follows them with"
        " this share of its gain",
    )
    relock_s: float = setting(
        3.0,
        unit="s",
        above=0.0,
        maximum=3600.0,
        doc="a coast this long ends on the axles once they agree with each other and move as the "
        "train can (a coast must not outlive the wheels' recovery)",
    )
    max_coast_s: float = setting(
        3.0,
        unit="s",
        above=0.0,
        maximum=3600.0,
        doc="with an accelerometer, a coast of the causal filter (TrainOdometer) this long "
        "relocks on the wheels even where they disagree with its prediction, by up to what a "
        "grade explains (a coast on a bias that lags a grade runs off the train, and nothing "
        "mends it later; a value at or below relock_s relocks as soon as relock_s has passed)",
    )
    smoother_max_coast_s: float = setting(
        10.0,
        unit="s",
        above=0.0,
        maximum=3600.0,
        doc="max_coast_s in the batch smoother's three passes (the smoother bridges a coast from "
        "both its ends; a pass's coast ended early would put a bridge's end on wheels that may "
        "still slide)",
    )
    runaway_coast_s: float = setting(
        15.0,
        unit="s",
        above=0.0,
        maximum=3600.0,
        doc="with an accelerometer, a coast past max_coast_s (smoother_max_coast_s) relocks on "
        "wheels only within what a grade its bias has not learnt explains (grade_accel_mps2), "
        "and on any wheels once it has lasted this long (every wheel may slide for seconds "
        "under braking; a coast must never run away)",
    )
    standing_speed_mps: float = setting(
        0.05,
        unit="m/s",
        above=0.0,
        maximum=10.0,
        doc="a wheel slower than this while the train rolls (at least half of the axles faster "
        "than rolling_speed_mps) is locked or its sensor dead; more than half slower: the "
        "train stands still",
    )
    rolling_speed_mps: float = setting(
        1.0,
        unit="m/s",
        above=0.0,
        maximum=100.0,
        doc="see standing_speed_mps",
    )
    accel_track_ratio: float = setting(
        0.5,
        unit="1",
        above=0.0,
        maximum=1.0,
        doc="with an accelerometer the causal filter's tracker (TrainOdometer) follows the axles"
        " with this share of its gain (the accelerometer predicts; the axles only correct)",
    )
    smoother_accel_track_ratio: float = setting(
        0.1,
        unit="1",
        above=0.0,
        maximum=1.0,
        doc="accel_track_ratio in the batch smoother's three passes: a pass the wheels drag less"
        " leaves them out sooner and longer, and the smoother bridges from both ends (the causal"
        " TrainOdometer, with no backward pass to mend a coast, keeps accel_track_ratio)",
    )
    bias_track_s: float = setting(
        0.5,
        unit="s",
        minimum=0.0,
        maximum=600.0,
        doc="with an accelerometer the causal filter's bias also learns the tracker's lag behind"
        " the used axles where no slip or slide explains it: a 1 m/s lag moves it by"
        " 1/(bias_time_s * bias_track_s) m/s^2 a second (a grade that changes steadily; 0: off)",
    )
    smoother_bias_track_s: float = setting(
        0.0,
        unit="s",
        minimum=0.0,
        maximum=600.0,
        doc="bias_track_s in the batch smoother's three passes (0: off; 0.5 helps on graded track"
        " with one live wheel, and costs where driven wheels slip together)",
    )
    jerk_limit_mps3: float = setting(
        2.0,
        unit="m/s^3",
        above=0.0,
        maximum=1000.0,
        doc="without accelerometer, the predicted train acceleration follows the trusted axles no"
        " faster than this (brakes and notches build up over seconds; a wheel's slip or "
        "stiction is faster)",
    )
    low_speed_mps: float = setting(
        1.0,
        unit="m/s",
        above=0.0,
        maximum=100.0,
        doc="below this speed the pulses are sparse and the speed gate widens linearly towards "
        "standstill",
    )
    low_speed_gate_mps: float = setting(
        0.2,
        unit="m/s",
        minimum=0.0,
        maximum=10.0,
        doc="what the speed gate gains at standstill",
    )
    standstill_turn_m: float = setting(
        0.3,
        unit="m",
        minimum=0.0,
        maximum=100.0,
        doc="a train at rest (more than half of its axles slower than standing_speed_mps, the"
        " speed below low_speed_mps) rolls again once half of its axles have turned more than"
        " this plus a pulse; an axle that turns twice as far while it stands slips or its"
        " sensor counts spurious pulses, and is left out",
    )

    def __post_init__(self) -> None:
        check_fields(self, numbers_as_float=True)

    @classmethod
    def describe(cls) -> list[dict[str, Any]]:
        """Every field: name, default, unit, range and documentation (as
        :meth:`slipslide.Settings.describe`)."""
        return describe_fields(cls)

    @classmethod
    def from_mapping(cls, values: dict[str, Any], *, file: str | None = None) -> FusionSettings:
        """Build from a settings table (``[fusion]``), naming the file and key on error."""
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise InputError(
                    f"unknown fusion setting (known: {', '.join(sorted(known))})",
                    file=file,
                    field=f"fusion.{key}",
                )
        try:
            return cls(**values)
        except InputError as exc:
            raise InputError(exc.message, file=file, field=f"fusion.{exc.field}") from None
