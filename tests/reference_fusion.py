"""Slow, plain reference of the fused train odometry (docs/fusion.md, ALGORITHM.md section 8).

Written from docs/fusion.md alone, without reading the compiled engine, so that the two
implementations check each other (STYLE.md, "The compiled engine": an independent slow
reference is the oracle). Plain Python loops over the samples; the comments carry the spec's
step and rule numbers. Nothing here imports ``slipslide``: the inputs are plain numbers and
arrays, and the one place that maps the library's settings onto them lives in
``tests/test_reference_fusion.py``.

How this reference reads the places where docs/fusion.md leaves a choice
------------------------------------------------------------------------
1. ``T = 1 / sample_rate_hz``; ``readmit_n = max(1, round(readmit_s / T))`` with Python's
   ``round`` (ties to even; the tests avoid exact ties).
2. Step 1 gain: ``P = solve_discrete_are(A^T, H^T, Q, R)`` (the filter DARE is the control
   DARE of the transposed system), ``K = P H^T / (H P H^T + R)``.
3. Step 2 rule 1 uses the bias ``b``, the tracker ``P, Ap`` and the scales as they stood
   after sample ``k-1`` (a rule 5 update "takes effect from the next sample"). ``Ap`` is
   only moved by rule 1 without an accelerometer and by the common-mode branch.
4. Step 2 rule 2, common mode: "the gates keep their values" is read as ``gate_i``; the
   drift gate ``dgate_i``, defined after that branch, uses the common-mode ``P_pred``, and
   so do rules 5 (tracker) and 6 (``V = P_pred``).
5. Step 2 rule 6: ``min_i e_i`` and ``max_i e_i`` run over every axle (not only candidates),
   with the ``e_i`` of rule 2 (after a common-mode update). As written, both clamps can
   never change ``V`` (every ``u_i > P_pred`` makes ``min(P_pred, min u_i) = P_pred``);
   they are kept literally anyway. The bounds' side open (same sample, after those
   clamps): if ``max_i u_i - min_i u_i <= min_i gate_i`` (over every axle, rule 2's
   ``u_i`` and ``gate_i``; non-strict, as written), then if ``min_i e_i > 0``
   ``C_hi += T (min_i u_i - V)``, else if ``max_i e_i < 0`` ``C_lo += T (V - max_i u_i)``,
   ``V`` the coast step's after its clamps (so ``P_pred``); neither when the ``e_i`` have
   both signs (or one is 0). These widenings are permanent (``C``), added before rule 7's
   bounds of the same sample, and only the causal filter's bounds show them (Step 3's
   bounds are its own rule 7).
6. Step 2 rule 7: "while coasting" means ``coast > 0`` after rules 5/6 of the same sample,
   i.e. on every sample of a coast; the sample that ends a coast already has ``open = 0``
   and the width moved into ``C``.
7. Step 3 rule 3: the backward pass uses the same gain ``K_i`` (same ``T``, sigma_u, ``q_i``)
   and starts its observer by Step 1's start rule on ``y_i^R`` (at rest:
   ``x(0) = [0, 0, 0, 0]``); its bias starts at ``f^R(0)``; ``has_free`` is the same (it
   is a property of the axles).
8. Step 3 rule 6: ``Aa`` and ``Ab`` are clamped to ``[-d_max, a_max]`` in every kind of gap
   (the sentence before the list); ``Va``, ``Vb`` are the rule 5 values unclamped. The end
   gap's accelerometer ``A_c`` has the limits widened by ``grade_accel`` (reading 25), ``Aa``
   (without one) does not.
   ``A(k) = (V(k) - V(k-1)) / T`` and ``dD`` use ``V(k-1)`` of the sample before, which at
   ``g0`` is the trusted (rule 5) value.
9. Step 3 rule 7: a log with no trusted sample at all has no gap width (``open = 0``,
   ``C = 0``), as the engine does; the spec defines ``v_g = 0`` for this case ("none") but
   gives no width, so the bounds are then ``0 -/+ base``, certain where nothing is known
   (see ``test_a_log_with_no_trusted_sample_has_honest_bounds``). It happens: F2 rejects
   every axle at the end of the log and B, reversed, at its start.
10. Step 3 rule 8 uses the fixed scales and the rule 5/6 ``dD(k)``; the streaming rule 8
    ``s_i`` after sample ``k``'s update and ``D(k) - D(k-1)``, in ``fuse(smooth=False)`` too.
11. ``powered`` is a plain bool here; the mapping in the tests turns ``None`` into ``False``.
    ``braked`` (one bool per axle, like ``powered``) is optional everywhere: ``None`` means
    every axle braked (the spec's default), so callers written before it still run.
12. Rule 10: "D grows by more than 10 m" is ``D(N-1) - D(0) > 10``.
13. Step 2 rule 5, "if dD > 1e-9 m": a dD within 1e-12 m of the threshold is a tie that
    two correct implementations may decide either way; when a candidate's observer moves
    then, the scales differ slightly. Such samples are counted (``extra["scale_ties"]``)
    and the comparison then holds the scales to 1e-9 instead of 1e-12. (The rule read
    "dD > 0" until a drawn 10 Hz log stood for 25 s with D moving by ulps while an
    observer settled: 251 ties, the scales 3e-7 apart.)
14. Inputs: the counts are rebased (``n_i(0) = 0``) before Step 1, so ``y_i(0) = 0``; at
    rest the forward observer starts at ``[0, 0, 0, 0]`` like the backward one.
19. Step 1, start rule (:func:`start_state`, written from docs/fusion.md; the docstring of
    ``slipslide.observer.start`` says the same, its code is not called): ``M`` uses
    Python's ``round(1.0 / T)``; the parabola is fitted by ``numpy.linalg.lstsq`` on the
    design matrix ``[1, t, t^2]`` (against ``fit_start`` it differed by <= 3e-14 on 100
    drawn logs, never in the decision);
    both comparisons are strict (``>``), and the rule has no setting here (the library's
    ``observer_start = "auto"``, its default, is what docs/fusion.md describes).
15. Step 2 rule 2, at rest: tested before the gates with ``u_i = v_i(k) / s_i`` (the scales
    after sample ``k-1``); ``standing_i`` uses the train's roll over every axle (reading
    43's majority, or some axle with rule 1's prediction, reading 44; ``max_j u_j``
    before 54999fa). The drift mean
    is fed when ``fast_i`` is false after the common-mode branch.
16. Step 2 rule 2b: ``R``, ``best`` and ``V_r`` use the ``e_i`` of rule 2 (after common
    mode); the gap to ``P_pred`` (accelerometer; its bound ``allow`` is reading 38's) is
    checked before the group ``G``.
17. Step 3 rule 6, the wheel clamp: applied to every gap sample after the gap's own formula;
    in an end gap the recursion ``V(k-1) + T A_c`` uses ``V(k-1)`` clipped at 0 only (the
    clamp is "then"), while ``dD`` and ``A`` use the clamped ``V(k-1)``.
18. Step 3 rule 4: the runs are cleared in B's ``candidate`` and ``anomalous`` only; a run
    that is not cleared keeps B's states (``state^B`` where F2 is not anomalous).
20. Step 3 rule 5b: ``island_n = round(island_s / T)`` (Python's ``round``); the runs are
    those of rule 5's trusted samples, found once before any is joined (joining one
    cannot change another's neighbours: maximal runs are separated by gaps already); the
    run and its neighbours are tested on ``U(k)`` only. ``E_i(k)`` becomes true for the
    axles of ``U(k)`` alone, as written: a candidate outside ``U(k)`` (a driven axle while
    a free-rolling one is used) keeps ``E_i(k) = false``, so rule 8 follows its own
    count there. Rule 6's ``Va, Aa, Vb, Ab`` and ``b_a`` are then those at the ends of the
    joined gap, and rule 7's creep term skips the island (its ``U`` is empty).
21. Step 3 rule 6, the anchors (:func:`anchor_speeds`): ``anchor_n = round(anchor_s / T)``
    (Python's ``round``); only an interior gap with an accelerometer and ``anchor_n > 1``
    takes the medians, both carried with the one ``b_a`` (F2's bias after ``ka``), also
    for ``Vb``. The medians replace ``Va, Vb`` in the bridge only: rule 7's ``v_g`` keeps
    rule 5's ``V(ka)``, ``V(kb)``. "Trusted" is after rule 5b (an island stops the walk);
    the walk also stops at a sample of another gap. The sums are accumulated from the
    gap's end outwards, one sample at a time.
22. Step 2 rule 2, common mode on the slower side with an accelerometer: ``A_pred`` is rule
    1's clamped value and ``g_i = a_i(k) / s_i`` of the pass itself (the reversed observer's
    in the backward pass, so ``tau g_i`` and ``tau A_pred`` are forward-time values); both
    comparisons are non-strict, as written. ``tau = 1`` in F1, F2 and the streaming filter,
    ``-1`` in B.
23. Step 3 rule 9 (:func:`intervals`): the runs are of ``state_i != 0``, the passes'
    states of rule 4 (``extra["pass_state"]``, before any is rewritten), joined across
    samples of ``E_i(k)`` as rule 8 uses it, i.e. after rule 5b: an island's used axle is
    left out there, so one interval may join an anomaly before an island to one after it.
    A sample with ``state_i = 0`` and ``E_i`` false ends an interval; one runs from its
    first anomalous sample to its last, and the left-out samples before the first and
    after the last (a pass's readmission) are in no interval and keep ``state = 0`` in the
    output. A stretch left out with no anomalous sample gives no interval. A dead axle
    (rule 0) is left out everywhere (``left_out`` true, its distance the train's). ``E``
    at ``k = 0`` is read like any sample, and an interval from ``k = 0`` has correction
    ``z - (y - y(0))`` at its last sample (0 before it); otherwise the value before it is
    taken at the sample before its first, which may be a left-out one. The causal
    filter's intervals (``Output.left_out = not candidate``) use its own per-sample
    states, which it keeps. The smoother's output states give the same intervals again
    (every sample of one carries its kind, every other sample is 0: an anomalous sample
    is always inside one), which is how the engine comparison reads them.
24. Step 2 rule 5 and Step 3 rule 7, the creep allowance: at a trusted sample ``k >= 1``
    (``W > 0``; in the smoother ``U(k)`` not empty after rule 5b, so an island adds
    nothing), with driven axles only (``U`` holds no unpowered axle) ``C_lo`` grows by
    ``creep_ratio * |dD|`` and, while ``A < -1e-9``, ``C_hi`` by the same; with an
    unpowered axle in ``U`` ``C_lo`` keeps its value and, while ``A < -1e-9``, ``C_hi``
    grows by ``brake_creep_ratio * (Wb / W) * |dD|`` instead (a braked free-rolling wheel
    creeps back too), ``Wb`` the number of axles of ``U`` with ``braked_i`` and ``W = |U|``
    (``U`` then holds unpowered axles only, rule 3); every axle braked gives ``Wb / W = 1``
    exactly, so the term is then the one written before ``braked`` existed, and no braked
    axle in ``U`` adds 0. Exactly one of the two ratios widens ``C_hi`` at a braking
    sample, never both (with no braked axle in ``U``, neither).
    ``A`` and ``dD`` are the trusted-sample values (the smoother's rule 5: fixed scales,
    forward observer), never rule 6's bridge ones.

25. Step 2 rule 1 and Step 3 rule 6, ``grade_accel``: with an accelerometer the prediction
    is ``clamp(f(k) - b, -d_max - grade_accel, a_max + grade_accel)`` in every pass (in B,
    reversed, ``-a_max - grade_accel .. d_max + grade_accel``: the widening is the same on
    both sides, so swapping the limits swaps nothing else), and so is an end gap's ``A_c``
    (with ``b_a``); without one ``A_pred = clamp(Ap, -d_max, a_max)`` and ``Ap`` itself
    keeps its unclamped value. Everything else that names the limits keeps them as they
    are: rule 2's feasibility tests (``g_i`` in ``[-d_max, a_max]``), ``limit_i``
    (``accel_margin``), rule 2b's group ``G``, rule 6's ``Aa``, ``Ab`` and its rate clamp
    (``accel_margin``), ``a_unc`` and Step 4. Rule 2's common-mode test on the slower side
    compares with this widened ``A_pred`` (reading 22: rule 1's clamped value).
26. Step 3 rule 6, ``braking_accel``: a gap brakes when it is interior, the log has no
    accelerometer, and ``Va - Vb > braking_accel * L`` (strict; ``Va``, ``Vb`` rule 5's
    ``V(ka)``, ``V(kb)``, there being no anchors without an accelerometer; ``L`` with its
    ``+ 2 T``). At each of its samples, after the Hermite: the every-axle-slips clamp is
    skipped, the every-axle-slides one applies, then ``V = max(V, min(max_i v_i / s_i,
    Va + (Vb - Va) tau / L))`` with ``max_i`` over every axle (every live one: a dead
    axle of rule 0 is not in the file), whatever its state and whether it is used, the
    forward observer's ``v_i`` and the fixed scales; then the rate clamp (from ``Va`` at
    ``g0``) and ``V >= 0`` as in every gap. Each sample's clamps read no other sample, so
    doing them sample by sample in one loop with the rate clamp is the spec's order.
    ``extra["braking_gaps"]`` lists those gaps; ``extra["bridge"]`` (the gap formula),
    ``extra["wheel_clamped"]`` (after the wheel clamps and the lift, before the rate
    clamp) and ``extra["chord"]`` (braking gaps only) are NaN elsewhere.
27. Step 2 rule 2, the braking witness (docs/fusion.md c1ea29e, 23a9558): tested on every
    sample of every pass (Step 3's F1, F2 and B as well as the causal filter alone: the
    spec scopes it by the log, not by the pass) of a log with at least one powered axle,
    except one without an accelerometer on driven axles only (``has_free`` false): so
    without an accelerometer with an unpowered and a powered axle, and with one whenever
    some axle is powered (driven axles only, or free-rolling ones too); otherwise ``h``
    stays 0 (no powered axle, or driven axles only without an accelerometer). "At least
    one powered axle" is over the live axles, as ``has_free`` (rule 0 took the dead ones
    out). With an accelerometer on driven axles only ``U(k-1)`` never holds an unpowered
    axle, so only a coast (``U(k-1)`` empty) counts; with an accelerometer and
    ``has_free`` both count, a free-rolling reference in ``U(k-1)`` or the accelerometer's
    coast. With an accelerometer the ``Ap`` it sets is read by nothing (rule 1 takes the
    accelerometer; as in reading 28). It is tested
    after the at-rest rule and the common-mode branch (its ``e_i`` and ``P_pred``) and
    before the per-axle tests, which then read its ``P_pred``, ``e_i``, ``m_i`` and
    ``agree_i`` on the same sample (``fast_i``, ``c_i``, the drift mean, ``dgate_i``), as
    do rule 2b, the tracker of rule 5 and rule 6's ``V = P_pred``. ``A_pred`` is rule 1's
    clamped value (with an accelerometer the one widened by ``grade_accel``, reading 25;
    neither the at-rest rule nor the witness moves it, so rule 6's
    ``A = A_pred`` keeps it); ``P`` itself is not set. "Empty (a coast)" is ``U(k-1)``
    empty. The count (docs/fusion.md d731529): ``h`` becomes ``h + 1`` when ``U(k-1)``
    holds an unpowered axle or is empty, ``tau A_pred < -braking_accel`` (strict) and every
    powered axle has ``e_i > gate_i`` (strict), and 0 otherwise; these speed conditions
    alone, so a noisy ``g_i`` or a spread does not restart the wait. It fires when then
    ``h >= readmit_n`` and, at this sample only, every powered axle has ``tau g_i <= 0`` and
    ``g_i`` in ``[-d_max, a_max]`` (non-strict, as written) and the powered axles'
    ``max u_i - min u_i <= `` the smallest of their ``gate_i`` (both over the powered axles
    only). "If then ``h >= readmit_n``, ..., and ...: ``h = 0``, ..." puts ``h = 0`` among
    the firing's actions: ``h`` is reset only when it fires (and when the speed conditions
    fail); with ``h >= readmit_n`` and a firing condition failing, ``h`` is kept, and keeps
    counting, so the next sample whose speed conditions hold tests the firing conditions
    again. ``tau`` as in reading 22. ``extra["witnesses"]`` counts the samples where it fired,
    ``extra["witness_held"]`` those where ``h >= readmit_n`` and a firing condition failed.
    ``Params.braking_witness = False`` (not a setting of the spec) leaves the rule out.
28. Step 2 rule 2, common mode with an accelerometer on driven axles only (``has_free``
    false): it runs only in "the causal filter alone" (``causal_filter(alone=True)``:
    ``fuse(smooth=False)``, which the streaming estimator equals), not in Step 3's F1, F2
    or B (``alone=False``, the default) but where they are the causal filter's (reading
    46), and there only "its every-axle-slower case": at
    least one ``e_i < -gate_i``, every ``e_i < 0``, ``tau A_pred >= 0`` and every
    ``tau g_i <= tau A_pred`` (``tau = 1``: the filter alone runs forward), with the usual
    ``max u_i - min u_i <= min gate_i`` and every ``g_i`` in ``[-d_max, a_max]`` (all
    non-strict as written); the every-axle-faster case never fires there. Firing:
    ``P_pred = mean_i u_i`` over all axles, ``Ap = mean_i g_i`` (``Ap`` is then read by
    nothing: with an accelerometer rule 1 does not use it), ``e_i`` again, the gates kept;
    the unpowered-axle mean is taken only with ``has_free``. Nothing else changes (the
    braking witness, which runs on such a log too, reading 27, comes after the branch and
    reads its ``P_pred`` and ``e_i``; rule 2b and rule 6 read them as after any common
    mode). ``extra["common_modes"]`` counts every firing of the branch,
    ``extra["driven_slower"]`` those of this case.
29. Step 2 rule 2, the wait of reading 28's case (docs/fusion.md 77843b7): that case also
    requires ``h_c >= readmit_n``. ``h_c`` is 0 at ``k = 0`` and, on every sample of a
    pass with an accelerometer and driven axles only (``has_free`` false), becomes
    ``h_c + 1`` if every axle has ``e_i < 0`` (strict, as written) and 0 otherwise,
    "counted before this test": with the ``e_i`` of rule 2 after the at-rest rule and
    before any common-mode update, whether or not the branch's other conditions hold,
    the current sample included. It is not reset when the case fires (the spec resets
    only the witness count ``h``); after a firing the recomputed ``e_i`` do not feed it.
    Step 3's passes count it too, and read it only where the case runs there (reading 46).
30. Step 3 rule 6, agreeing wheels (docs/fusion.md c6fc0a6, 51557cc, 99bae70, 4aaba06,
    d61f184;
    :func:`agreeing_band`):
    tested on every gap of a log with an accelerometer, ``has_free`` and at least 2 axles
    but a log with no trusted sample, "every axle" (and ``has_free``) being over the live
    axles (a dead axle of rule 0 is not in the file, so it neither counts towards the 2,
    nor makes ``has_free``, nor spreads the wheels), used or not, whatever its state, with
    the forward observer's ``v_i`` and the fixed scales, at island samples too (they are
    gap samples).
    ``q_i`` is the pulse distance (this reference takes counters only; for a speed channel
    it would be Step 1's quantum, resolution x ``speed_gate_pulse_s``). ``tol(k)`` takes
    that sample's ``lo(k)``; every comparison is non-strict, as written. ``tau = (k - ka) T``
    with ``ka = g0 - 1`` (an interior or end gap); the ``V(ka)`` test is made where
    ``g0 > 0`` (interior and end gaps), the ``V(kb)`` one where ``g1 < N - 1`` (interior and
    start gaps), both with rule 5's ``V`` (not the anchors; rule 5b applied). A log with no
    trusted sample at all is not tested (51557cc). The midrange ``c(k) = (lo + hi) / 2``
    only decides whether the gap qualifies (the spread, reach and grade tests); the speed is
    not ``c`` (99bae70). Order: the gap's own formula (and its rule 7 widths) as usual, then,
    if the wheels agree at every sample, ``V(k) = min(max(b(k), lo(k)), hi(k))`` replaces
    it on the whole gap (never on part of it), with ``b(k)`` the clipped formula of the
    bounds below (the same ``b`` feeds the band and ``apart``: before the every-axle rules
    and the rate clamp, ``max(0, .)``; to the band the clip matters only where ``lo < 0``,
    ``max(b, lo)`` being otherwise the same with or without it); an end gap's chain is
    computed in full first, so its ``V(k-1)`` is its own clipped chain, never the
    band-kept ``V`` (as the spec says); the every-axle slip/slide clamps (and the braking
    lift, which needs no accelerometer and so never meets this rule) are skipped there;
    then the rate clamp exactly as at every gap (at ``g0`` from the bridge's start speed:
    the anchored ``Va`` at an interior gap, ``V(ka)`` at an end gap; none at ``k = 0``),
    ``V >= 0``, ``dD``, ``A``. "None of them locking" is read as a consequence of the
    spread test, not a test of its own. The bounds (51557cc): ``b(j)`` is the gap's
    formula as computed above (an interior gap's with the anchored ``Va, Vb``; a start
    gap's line, which may go below 0; an end gap's chain, already clipped sample by
    sample), then ``max(0, .)``; ``apart(k) = sum_{j=g0..k} T (b(j) - V(j))`` with this
    rule's band-kept ``V(j)`` (before the every-axle rules, which it skips, and the rate
    clamp), a plain sum (no trapezoid), in order of ``j``; ``open(k) += |apart(k)|`` at
    every gap sample, and ``|apart(g1)|`` joins the gap's ``C`` increment at ``kb`` (an
    interior or a start gap; an end gap has none); rule 7's ``v_g`` and ``gap_width`` are
    otherwise unchanged. ``extra["agreeing_gaps"]`` lists the gaps it bridged,
    ``extra["band_lo"]`` and ``extra["band_hi"]`` hold their ``lo(k)``, ``hi(k)`` and
    ``extra["apart"]`` their ``apart(k)`` (NaN elsewhere); ``extra["bridge"]`` is then the
    band-kept ``V(k)``.
    ``Params.agreeing_wheels = False`` (not a setting of the spec) leaves the rule out.
    The grade test (4aaba06), a third condition at every sample of the gap, tested after
    the spread and reach tests of the same sample (the order cannot change the outcome):
    ``|c(k) - b(k)| <= tol(k) + grade_accel * r(k)``, non-strict as written, ``tol(k)`` the
    spread test's (with that sample's ``lo(k)``), ``grade_accel`` the setting itself
    (``Params.grade_accel``, the library's ``grade_accel_mps2``; not ``a_unc``), and
    ``b(k)`` the same clipped bridge as the bounds' below, ``max(0, .)`` of the gap's
    formula as computed (an interior gap's with the anchored ``Va, Vb``; an end gap's
    chain already clipped sample by sample, its ``V(k-1)`` its own chain), before the
    every-axle rules, the traction cap and the rate clamp. ``r(k)``: at an interior gap
    ``tau (L - tau) / L`` with ``tau = (k - ka) T`` and ``L = (g1 - g0 + 2) T``; at a
    start gap from a standstill (reading 36: "a start gap from a standstill is one", an
    interior gap) the same formula with that gap's ``ka = -1``, ``tau = (k + 1) T`` and
    ``L = (kb + 1) T`` (equal to ``(g1 - g0 + 2) T`` there, ``g0 = 0``); at an end gap
    ``tau = (k - ka) T``; at any other start gap ``(kb - k) T``, the time to the gap's
    end. With ``Params.rest_start_gap = False`` a start gap from a standstill is bridged
    by the extrapolation and so takes ``(kb - k) T`` (the reading follows the bridge the
    gap has). ``r`` is 0 nowhere inside a gap (``tau >= T`` and ``L - tau >= T``), so the
    allowance is more than ``tol`` at every sample. ``Params.agreeing_grade_test = False`` (not a
    setting of the spec) leaves the grade test out, the rule as it read before 4aaba06.
    Both readings (d61f184), the bounds alone: tested on every gap the rule does not
    bridge, of a log with an accelerometer and at least 2 (live) axles, ``has_free`` or
    not, but a log with no trusted sample; the gap qualifies if its wheels pass the spread
    and reach tests above at every sample (the grade test not made), read as "the rule
    does not run" being exactly driven axles only or the grade test refusing (a gap the
    spread or reach test refuses never qualifies; with ``has_free`` and the grade test on
    a gap that passes all three is the rule's own). ``V`` is untouched: the gap's formula,
    then the every-axle clamps, rule 5a's floor, the traction cap, the rate clamp and
    ``V >= 0`` as at any gap. ``apart(k) = sum_{j=g0..k} T (b(j) - kept(j))``, a plain
    sum in order of ``j``, with ``b(j)`` the rule's clipped bridge (``max(0, .)`` of the
    gap's formula as computed, before every rule after it) and ``kept(j) = min(max(b(j),
    lo(j)), hi(j))``; ``open(k) += |apart(k)|`` at every gap sample and ``|apart(g1)|``
    joins ``C`` at ``kb`` (an interior, a rest start or a start gap; an end gap has none),
    as the rule's bounds. Not tested where the rule itself is switched off
    (``Params.agreeing_wheels = False``, the spec before c6fc0a6, which had no such
    clause); with ``Params.agreeing_grade_test = False`` the grade test never refuses, so
    only driven-only gaps take the clause. ``extra["both_readings_gaps"]`` lists the gaps
    whose bounds it widened, ``extra["both_apart"]`` their ``apart(k)`` (NaN elsewhere;
    ``extra["apart"]``, ``band_lo``, ``band_hi`` stay the rule's own).
    ``Params.both_readings = False`` (not a setting of the spec) leaves the clause out.
31. Step 3 rule 5a, braking on a sliding rail (docs/fusion.md fc9f8c7): tested at every
    sample of a log with an accelerometer whose ``U(k)`` (rule 4's, before rule 5b) is not
    empty, after rule 4's states and used set and before rule 5b, so the islands are the
    runs of trusted samples that this rule leaves (a sample it empties is a gap's for 5b and
    below). "Some axle that rolls" runs over every live axle (a dead one of rule 0 is not in
    the file), used or not, whatever ``E_i(k)`` (in effect over the left-out axles: a used
    axle is a candidate of F2 and of B after rule 4's clearing, and a pass's candidate is
    never anomalous, Step 2 rule 2, so rule 4 gives it state 0). ``u_i(k) = v_i(k) / s_i``
    with the forward observer and F1's fixed scales, ``>= rolling_speed`` non-strict as
    written; ``state_i(k)`` is rule 4's (``state^F2`` if F2 calls it anomalous, else
    ``state^B``), not rule 9's rewritten output states. The mean ``(1/W) sum_{i in U(k)}
    a_i(k) / s_i`` (forward observer, fixed scales) over ``U(k)`` before the rule, ``<
    -braking_accel`` strict. Every axle of ``U(k)`` with ``braked_i`` gets ``E_i(k) = true``
    (so rule 8 follows the train's ``dD`` for it and rule 9 joins intervals across it);
    ``U(k)`` is the rest of the old ``U(k)``, rule 3 is not run again (the powered
    candidates beside a free axle that left do not step in), and with none left the sample
    is a gap's: to rule 5b a run's empty neighbour, rule 6 bridges it, rule 7's creep
    skips it. Where the rest is not empty, rule 5's means, ``W`` and ``Wb`` (then
    0: the rest is unbraked) are over the rest. The rule reads only rule 4's results, so it
    is tested on each sample alone. ``extra["sliding_rail"]`` marks the samples where it
    took an axle out; ``Params.sliding_rail = False`` (not a setting of the spec) leaves the
    rule out. The axle that slides must be braked since f9ca16c (reading 33).
32. Step 2 rule 2, the free-rolling common mode (docs/fusion.md 830df2e): tested on every
    sample of every pass (the causal filter alone and Step 3's F1, F2 and B: the spec
    scopes it by the log, "with an accelerometer and at least 2 unpowered axles", and its
    ``tau`` is reading 22's, -1 in B) of a log with an accelerometer and at least 2
    unpowered axles, over the live axles (a dead one of rule 0 is not in the file). It is
    tested after the at-rest rule and the common-mode branch, and only where that branch
    did not fire on this sample ("did not move the prediction" is read as "did not
    fire": a firing always sets ``P_pred``, even to the value it had), and before the
    braking witness, which then reads its ``P_pred`` and ``e_i`` (as do the per-axle tests,
    rule 2b, rule 5's tracker and rule 6's ``V = P_pred``, as after any common mode). Its
    conditions are over the unpowered axles only but where written otherwise: at least one
    ``e_i < -gate_i`` (strict), every ``e_i < 0`` (strict) and ``e_i >= -2 gate_i``
    (non-strict), ``tau A_pred >= 0`` with rule 1's clamped ``A_pred`` (reading 25), every
    ``tau g_i <= tau A_pred``, ``max u_i - min u_i <= min gate_i``, every ``g_i`` in
    ``[-d_max, a_max]`` (non-strict, as written), and none has ``u_i < standing_speed``
    while the train rolls (reading 43's majority over every axle or reading 44's
    prediction clause, as ``standing_i``;
    ``max_j u_j > rolling_speed`` before 54999fa; strict both), with the ``e_i`` of rule 2
    after the at-rest rule. Firing:
    ``P_pred`` and ``Ap`` the means of ``u_i`` and ``g_i`` over the unpowered axles (``Ap``
    is then read by nothing: with an accelerometer rule 1 does not use it), ``e_i = u_i -
    P_pred`` for every axle, the gates kept; nothing else (``h``, ``h_c``, ``m_i``,
    ``agree_i``) changes. With every axle unpowered it never fires (the common mode above
    fires wherever it would). ``extra["free_common_modes"]`` counts its firings (not in
    ``extra["common_modes"]``); ``Params.free_common_mode = False`` (not a setting of the
    spec) leaves the rule out.
33. Step 3 rule 5a, the sliding axle is braked (docs/fusion.md f9ca16c): reading 31's "some
    axle that rolls" with ``state_i(k) = 2`` runs over the live axles with ``braked_i``
    only, used or not, whatever ``E_i(k)``, powered or not: the rule's text says "some
    braked axle", so an unbraked driven axle read sliding does not fire it either (the
    spec's reason names only the unbraked free-rolling one, its sensor's glitch). The
    rest is reading 31's: the mean over ``U(k)``, and the axles that leave are ``U(k)``'s
    braked ones. With ``braked=None`` (every axle braked) nothing changes.
    ``Params.sliding_rail_braked_only = False`` (not a setting of the spec) lets any
    rolling axle's slide fire the rule, as reading 31 did.
34. Step 3 rule 6, driven wheels under traction (docs/fusion.md 9532108;
    :func:`traction_caps`): tested on every interior gap (after rule 5b, islands joined)
    of a log with an accelerometer and at least one powered axle (over the live axles, a
    dead one of rule 0 not being in the file), agreeing wheels or not; never at a start or
    an end gap (without an accelerometer: reading 35). ``m = max(1, round(TRACTION_HALF_S / T))`` (Python's ``round``; ``TRACTION_HALF_S``
    = 0.5 s is a constant of the spec, not a setting). The rise test reads the bridge's own
    ``w`` (``w(ka) = 0``, ``w(k)`` for ``g0 .. kb``, F2's ``b_a``) and the ``Va, Vb`` the
    bridge used (the anchored medians where ``anchor_n > 1``, rule 5's ``V(ka), V(kb)``
    otherwise), ``> 1e-9`` m/s^2 (not a level bridge's rounding, docs/fusion.md), with
    ``h1 = max(k - m, g0)`` and ``h2 = min(k + m, kb)``, so
    ``h2 - h1 >= 1`` always: it is the slope of the bridge formula between ``h1`` and ``h2``
    (at ``kb`` the formula gives ``Vb``), whatever the agreeing wheels then make of the
    bridge. ``c(k)`` takes the axle distances ``y_i`` (``q_i`` times the rebased counts,
    reading 14) at ``k1 = max(k - m, ka)`` and ``k2 = h2`` (both trusted ends may be read)
    divided by ``(k2 - k1) T`` times F1's fixed scale ``s_i``, the largest over the powered
    axles (used or not, whatever their state), plus ``q_d / ((k2 - k1) T)`` with ``q_d`` the
    largest ``q_i`` of the powered axles; ``c(k) >= rolling_speed`` non-strict. Order, per
    sample: the gap's formula, the agreeing wheels' band (if the gap qualifies) or the
    every-axle slip/slide clamps, then ``V(k) = min(V(k), c(k))``, then the rate clamp (at
    ``g0`` from the anchored ``Va``, unchanged), ``V >= 0``, ``dD``, ``A``. Nothing else
    reads the cap: rule 7's widths (``v_g``, ``apart``, whose ``V`` is the band-kept one
    before the cap) are unchanged, and the rise test and ``c(k)`` read no rule 6 ``V``, so
    each sample is capped on its own. ``extra["traction_gaps"]`` lists the gaps it was
    tested on, ``extra["traction_cap"]`` holds ``c(k)`` where both conditions hold (NaN
    elsewhere), ``extra["traction_capped"]`` marks the samples whose ``V`` it lowered;
    ``extra["wheel_clamped"]`` is ``V`` before it. ``Params.traction_cap = False`` (not a
    setting of the spec) leaves the rule out. Reading 35 takes the rule to the interior
    gaps without an accelerometer.
35. Step 3 rule 6, driven wheels under traction without an accelerometer (docs/fusion.md
    fdd34b8; :func:`traction_caps` with :func:`hermite`): tested on every interior gap of
    a log without an accelerometer and with at least one powered axle, braking gap (rule
    6's "without an accelerometer that brakes") or not; still never at a start or an end
    gap. The rise test is ``H(h2) - H(h1) > 1e-9`` m/s, ``h1, h2`` as in reading 34,
    ``H(h)`` the gap's cubic Hermite formula before the clip at 0 and before the every-axle
    rules, with the ``Va, Aa, Vb, Ab`` the bridge used (rule 5's ``V(ka), A(ka), V(kb),
    A(kb)``, ``Aa, Ab`` clamped to ``[-d_max, a_max]``; no anchored medians, which belong to
    the accelerometer bridge) at ``s = (h - ka) T / L``, so ``H(ka) = Va`` and ``H(kb) =
    Vb`` when ``h`` reaches a trusted end. Everything else is reading 34's: ``m``, ``c(k)``
    over ``k1 = max(k - m, ka)``, ``k2 = h2``, ``c(k) >= rolling_speed``, the cap after the
    every-axle clamps and the braking gap's lift to the fastest wheel (capped by the
    chord), before the rate clamp (at ``g0`` from rule 5's ``Va``), ``V >= 0``, ``dD``,
    ``A``; rule 7's widths are unchanged, and the same diagnostics and switch
    (``Params.traction_cap = False`` leaves it out with and without an accelerometer).
36. Step 3 rule 6, a gap at the start of a log whose train stood there (docs/fusion.md
    80fa05e): a start gap (``g0 = 0``; not a log with no trusted sample) of a log whose
    every live axle (a dead one of rule 0 is not in the file; this reference takes
    counters only, so "every axle a counter" always holds) had Step 1's forward start rule
    say at rest (``e_i = v0_i = a0_i = 0``; the backward pass's start rule is not read) is
    bridged by the interior gap's code with ``ka = -1``: ``Va = 0``, ``Aa = 0`` (both as
    rule 5's values too, so rule 7's ``v_g = max(0, V(kb))``), ``L = (kb + 1) T``, ``tau =
    (k + 1) T``. With an accelerometer ``b_a = F2.bias[0]``, ``w(-1) = 0``, ``w(k)`` for
    ``k = 0 .. kb``, the anchored median ``Vb`` (where ``anchor_n > 1``) and no median at
    the standstill's end (``Va`` stays 0); without one the Hermite with ``Va = Aa = 0``,
    and the braking gap's test ``Va - Vb > braking_accel L`` (which then never holds).
    Then every rule of an interior gap as written: the agreeing wheels (their reach test
    only from ``V(kb)``, ``g0 = 0`` having no sample before it, as reading 30 already
    read it), the every-axle rules, the driven wheels under traction (readings 34, 35:
    rise window ``h1 = max(k - m, 0)``, ``c(k)``'s ``k1 = max(k - m, 0)``), the rate
    clamp at ``k >= 1`` only (``V(0)`` is the bridge's, not clamped from ``Va = 0``: the
    spec's clamp starts at ``k = 1``), ``V >= 0``, ``dD``, ``A``; rule 7's interior
    ``gap_width_at(tau, L)`` at each gap sample and ``gap_width(L)`` (plus ``|apart(g1)|``
    where the agreeing wheels bridge it) added to ``C`` from ``kb`` on. Any other start
    gap keeps ``V(k) = Vb - Ab (kb - k) T`` and the start gap's widths.
    ``extra["rest_start_gaps"]`` lists the gaps so bridged; ``Params.rest_start_gap =
    False`` (not a setting of the spec) bridges every start gap by the extrapolation.

37. Step 2 rule 6, the tracker's offset (docs/fusion.md 19afc37): where a coast begins
    (``coast = 0`` at rule 6) ``o_c = |P(k-1) - V(k-1)|`` with ``P`` and ``V`` as they stood
    after sample ``k-1`` was processed (rule 5's tracker update and train speed of that
    sample, or at ``k = 1`` the start values, ``P = V``), never sample ``k``'s ``P_pred``
    (nor a common mode's or the witness's): taken, like ``v_c``, once per coast and kept
    through it. ``coast_width(t, v, o)`` takes it in both places that call it: rule 5's
    ``C`` increment as the coast ends and rule 7's ``open`` while it runs. Only the causal
    filter's bounds show it (Step 3's passes run the filter too, but their bounds are
    Step 3's rule 7). ``Params.coast_offset = False`` (not a setting of the spec) forces
    ``o_c = 0`` in ``coast_width``, the width as the spec read before 19afc37 (rule 2b's
    relock bound, reading 38, keeps the recorded ``o_c``).
38. Step 2 rule 2b, the relock's bound with an accelerometer (docs/fusion.md 563de1f):
    ``|V_r - P_pred| <= allow`` (non-strict, as written; ``V_r`` and ``P_pred`` as in
    reading 16), ``coast`` the coast's length before this sample (rule 6 adds ``T`` after
    the relock test: a coast of ``j`` samples reads ``j T``, accumulated by ``coast + T``),
    both comparisons with it strict (``<``) as written: ``allow = speed_gate + a_unc *
    coast`` while ``coast < max_coast_s``; else ``allow = speed_gate + o_c + grade_accel *
    coast`` while ``coast < max(max_coast_s, runaway_coast_s)``; else no bound. In Step 3's
    passes ``max_coast_s`` reads ``smoother_max_coast_s`` (the passes' ``Params`` replace
    it), so the runaway limit is ``max(smoother_max_coast_s, runaway_coast_s)`` there.
    ``o_c`` is reading 37's, the current coast's (taken at its first sample; a relock
    test needs ``coast >= relock_s > 0``, so it is always set); ``Params.coast_offset =
    False`` forces only the bounds' ``o_c`` to 0 (reading 37), not this one.
    ``grade_accel`` is the setting itself (not ``a_unc``). Without an accelerometer
    nothing is required, as before.
    ``Params.grade_relock = False`` (not a setting of the spec) gives no bound once
    ``coast >= max_coast_s``, as the spec read before 563de1f.
39. Step 2 rule 2b, half of the rolling axles in the group (docs/fusion.md e76fb0e): with
    an accelerometer and ``max_coast_s <= coast < max(max_coast_s, runaway_coast_s)``
    (``coast`` and both comparisons as in reading 38; in Step 3's passes ``max_coast_s``
    reads ``smoother_max_coast_s``), no relock if ``2 |G| < |R|``: ``G`` counted over all
    axles as the spec defines it, ``R`` the rolling axles of reading 16. The band is the
    spec's own, so it holds with ``Params.grade_relock = False`` too (that switch lifts
    only the bound). Tested after ``V_r`` passes its bound, with the other "no relock"
    conditions of ``G`` (an empty ``G``, a ``g_i`` out of range); the order does not
    matter, each only refuses. ``Params.half_group = False`` (not a setting of the spec)
    drops the condition, as the spec read before e76fb0e.
40. Step 2 rule 5, the bias's lag term (docs/fusion.md 36647b0): with an accelerometer,
    after the running-mean update of ``b`` on the same sample, ``b = b - alpha_bias *
    bias_track * (V - P_pred)`` if ``bias_track > 0`` and ``(V - P_pred) * tau * A_pred <=
    0`` (non-strict, as written, so ``A_pred = 0`` always passes). ``V`` is rule 5's, after
    its clip at 0; ``P_pred`` the prediction as it enters rule 5 (after rule 2's common
    modes, the braking witness or rule 2b's relock, ``P_pred = V_r``, whichever set it
    last); ``A_pred`` rule 1's clamped value (reading 25), which nothing moves; ``tau``
    reading 22's (-1 in B, whose ``A_pred`` is the reversed log's). ``bias_track = 1 /
    bias_track_s`` (0 where the setting is 0) is derived from the pass's ``Params``; Step
    3's passes replace ``bias_track_s`` by ``smoother_bias_track_s``, as they do
    ``accel_track_ratio`` (default 0: no lag term there). The tracker of the same sample
    then reads this ``b`` nowhere (rule 1 of the next sample does).
41. Step 3 rule 6, braked wheels a sliding rail left out (docs/fusion.md ade12fe): rule 5a
    records, at each sample where it took axles out of ``U(k)``, the largest ``u_i(k) =
    v_i(k) / s_i`` (forward observer, F1's fixed scales) over the axles it took out (the
    braked axles of ``U(k)``, not the unbraked ones that stayed, nor any other axle); at
    every other sample there is no floor. The floor applies at such a sample only where it
    is a gap's sample after rule 5b (rule 6 bridges gaps only): a sample 5a emptied, or one
    it left with unbraked axles that rule 5b then joined to the gaps as an island's (the
    floor is still over the axles 5a took out, not over those 5b took out). Every kind of
    gap but a log with no trusted sample (interior, start, rest start, end), with an
    accelerometer or not (5a needs one, so only with one in effect). Order, per sample:
    the gap's formula, the agreeing wheels' band (if the gap qualifies) or the every-axle
    slip/slide clamps (and the braking gap's lift, which needs no accelerometer and so never
    meets this floor), then ``V(k) = max(V(k), floor(k))``, then the driven wheels' cap
    (readings 34, 35, which may take ``V`` below the floor again), the rate clamp (from
    ``V(k-1)`` as final, which includes an earlier sample's floor; at ``g0`` from the
    bridge's start speed), ``V >= 0``, ``dD``, ``A``. An end gap's chain ``V(k-1) + T A_c``
    is computed in full first (reading 30), so the floor does not feed the chain (it is
    the bridge's formula, before the rules after it). Nothing else reads the floor: rule
    7's widths, the agreeing wheels' ``b(k)`` and ``apart(k)`` (band-kept ``V``, before the
    floor), the traction cap's rise test and ``c(k)`` are unchanged; ``extra["bridge"]`` is
    still the gap's formula (band-kept) before it. ``extra["rail_floor"]`` holds the floor
    per sample (NaN where 5a took no axle out, trusted samples included) and
    ``extra["rail_floored"]`` marks the gap samples whose ``V`` it raised;
    ``extra["wheel_clamped"]`` is ``V`` after it, before the cap. ``Params.sliding_rail_floor
    = False`` (not a setting of the spec) leaves the floor out.
42. Step 2 rule 6, a braking coast's upper side (docs/fusion.md 59f11bb): at every coast
    sample, after the clamps (so with ``V = P_pred``, reading 5) and with reading 5's
    agreeing-axles test, the coast brakes if ``A_pred < -1e-9`` (strict; rule 1's clamped
    ``A_pred``, with an accelerometer the one widened by ``grade_accel``, reading 25: the
    ``A = A_pred`` the coast step takes; no ``tau``, as written: in B it reads the reversed
    log's ``A_pred``, but Step 3's passes' ``C`` is read by nothing, reading 5), and it has
    an axle faster than it if ``max_i u_i > V`` (strict), ``max_i`` over every axle as
    ``min_i e_i`` and ``max_i e_i`` there (the live axles, whatever their state, used,
    candidate or not; rule 2's ``u_i = v_i / s_i``). Then ``C_hi`` grows by ``T (max_i u_i
    - V)``, or by reading 5's agreeing term ``T (min_i u_i - V)`` where that applies and is
    larger: one of the two, the larger, per sample (with both applying it never is, since
    ``max_i u_i >= min_i u_i``, so the new term replaces it). Nothing else changes: the
    lower side (reading 5's every-axle-slower term), ``V``, ``dD`` and the distance.
    ``Params.braking_coast_open = False`` (not a setting of the spec) leaves it out, as the
    spec read before 59f11bb.
43. Step 2 rule 2, the majorities (docs/fusion.md 54999fa; :func:`majorities`): computed
    once per sample of every pass (the causal filter alone and Step 3's F1, F2 and B; in B
    with the reversed observer's speeds), from ``u_i = v_i(k) / s_i`` at this sample (the
    observer's speed and the scales after sample ``k-1``, reading 15), before the at-rest
    rule and any common mode (neither moves ``u_i``; only ``P_pred`` and ``e_i``, which
    the majorities do not read). ``n`` is the number of live axles (a dead one of rule 0
    is not in the file), powered or not, used, candidate or not, whatever their state.
    The train rolls when ``2 n_roll >= n`` with ``n_roll`` the axles with ``u_i >
    rolling_speed`` (strict; or with one of them and the prediction, reading 44), and
    stands still when ``2 n_stand > n`` with ``n_stand`` those with ``u_i <
    standing_speed`` (strict), both as written. The one roll of the
    sample is read by every rule that names it: the at-rest rule (``P_pred < low_speed``
    and the train stands still), ``standing_i`` (``u_i < standing_speed`` and the train
    rolls), the free-rolling common mode's "no unpowered axle stands" (reading 32), and
    rule 2b's ``R`` (the axles not ``standing_i``, so ``u_i >= standing_speed`` or the
    train does not roll) at the same sample. With ``rolling_speed < standing_speed`` (a
    setting nothing forbids) an axle may count in both; the two majorities are then both
    taken as written. With one or two axles both are as before 54999fa (one of one or
    two rolls; every one of one or two stands). Step 3 rule 5a's "some axle that rolls"
    (readings 31, 33) and rule 0's "below ``rolling_speed``" are other rules, unchanged.
    ``Params.majorities = False`` (not a setting of the spec) reads the train as rolling
    when some axle is faster than ``rolling_speed`` and standing still when every axle is
    slower than ``standing_speed``, as the spec read before 54999fa.
44. Step 2 rule 2, the train also rolls with the prediction (docs/fusion.md 14194d6;
    :func:`majorities`): the train rolls when ``2 n_roll >= n`` (reading 43) or when
    ``n_roll >= 1`` and ``P_pred > rolling_speed`` (both strict, as written). ``P_pred`` is
    rule 1's, as the spec names it: ``max(P + T A_pred, 0)`` of this sample, the tracker
    after sample ``k-1`` moved by this sample's ``A_pred`` (with an accelerometer
    ``f - b`` clamped to the limits widened by ``grade_accel``, without one the jerk-limited
    ``Ap``), as it stands before the at-rest rule (which reads the roll, so cannot come
    first and set it to 0) and before the common modes and the braking witness (which move
    ``P_pred`` after the at-rest rule); one roll per sample, so every rule that names it
    (reading 43's list) reads the same one. In Step 3's backward
    pass B it is the reversed pass's own rule-1 ``P_pred``, as every rule of that pass.
    ``n`` and ``n_roll`` are reading 43's (live axles, ``u_i = v_i(k) / s_i``). With one or
    two axles the clause adds nothing (``n_roll >= 1`` is already ``2 n_roll >= n``); with
    ``Params.majorities`` False it adds nothing either (some axle rolls). "Stands still"
    is unchanged. ``Params.rolling_prediction = False`` (not a setting of the spec) leaves
    the clause out, the majority alone, as the spec read before 14194d6.
45. Step 2 rules 2b and 6, the coast's starting line (docs/fusion.md 403b560): at a coast's
    first sample (``coast = 0``) rule 6 also sets ``a_c = A(k-1)``, the output ``A`` of the
    sample before (the last trusted one, rule 5's mean ``g_i`` over ``U``, not the
    accelerometer; ``A = 0`` if that is ``k = 0``), and ``on_line = true``; then, at every
    coast sample, the first included, ``on_line = false`` if some axle not standing
    (rule 2b's ``R`` read at this sample: ``standing_i`` of rule 2 with this sample's roll,
    over every live axle whatever its state, used, candidate or not) has ``|u_i - (v_c +
    a_c (coast + T))| > gate_i`` (strict, as written; rule 2's ``u_i = v_i / s_i`` and
    ``gate_i`` of this sample, ``coast`` before rule 6's ``coast + T``, so the line is read
    ``T`` after the coast's last trusted sample at its first sample). An empty ``R`` clears
    nothing. Once false it stays false until the next coast begins; nothing else reads it.
    Rule 2b reads it at the samples after (its ``U(k-1)`` empty means rule 6 ran at
    ``k-1``, so it is the value rule 6 left there). Where it holds, in the causal filter
    alone (``alone=True``, reading 28's: ``fuse(smooth=False)`` and the streaming
    estimator; not Step 3's F1, F2 or B, which compute it but do not read it, but where
    they are the causal filter's, reading 46), the whole
    accelerometer requirement ``|V_r - P_pred| <= allow`` is waived, in each of its three
    stages (reading 38; past the runaway there is none to waive); everything else of the
    relock stands: ``R``, ``best``, ``V_r``, the group ``G`` and its empty test, the half
    of ``R`` in the grade band (reading 39) and the ``g_i`` limits of ``G``. Reading the
    spec's "every wheel of the coast's rolling axles" (rule 2b) as rule 6's per-sample
    test over each sample's ``R``: an axle that stands at one sample is not tested there.
    Without an accelerometer there is nothing to waive. ``extra["on_line"]`` holds
    ``on_line`` after each sample (false at trusted samples), ``extra["line_waived"]``
    counts the relocks that the requirement would have refused and the waiver let
    through. ``Params.coast_line = False`` (not a setting of the spec) leaves the waiver
    out, as the spec read before 403b560.
46. Step 3, driven axles only (docs/fusion.md 762b2b1, 11285fa): with an accelerometer,
    ``has_free`` false and at least three axles, the three passes F1, F2 and B are the
    causal filter's in every respect: they keep ``accel_track_ratio``, ``bias_track_s``
    and ``max_coast_s`` (the ``smoother_*`` settings are then read by nothing), and run
    with ``alone=True``, so rule 2's driven common mode (readings 28, 29: every axle slower,
    after ``h_c >= readmit_n``) and rule 2b's waiver on the coast's line (reading 45) apply
    in each of them. "At least three axles, rule 0's dead ones left out" counts the live
    axles (rule 0 runs the steps on them "as if the dead ones were not in the file"), and
    ``has_free`` is read over the same live axles: four driven axles, one dead, keep the
    rule; three, one dead, do not. Axles that only fail at some samples (left out,
    standing, anomalous) still count: the test is on the log's axles, fixed over the log.
    In B the driven common mode reads ``tau = -1`` (the spec's "``tau = 1`` in a forward
    pass and ``-1`` in the backward one"; reading 28's ``tau = 1`` was the filter alone's,
    which runs forward): every ``e_i < 0`` etc. as written, ``tau A_pred >= 0`` and every
    ``tau g_i <= tau A_pred`` on the reversed log. Rule 2b's limits in those passes are the
    causal filter's: ``allow = speed_gate + a_unc coast`` while ``coast < max_coast_s``,
    the grade bound while ``coast < max(max_coast_s, runaway_coast_s)``, and the grade band
    of reading 39 with the same ``max_coast_s`` (the passes' ``Params`` keep them, so
    readings 38 and 39 read the causal filter's values). Nothing of Step 3 itself changes:
    rule 0, the exclusion (rule 4), the means (rule 5), rule 5a, the islands (5b), the gaps
    and their bridges, the anchors, the agreeing wheels (which need ``has_free`` and so
    never meet this rule), the floors and caps, the bounds (rule 7: the passes' ``C`` and
    coast widths are read by nothing), rules 8-10; F2's bias ``b_a`` of rule 6 is the bias
    of F2 as it ran, with the lag term where ``bias_track_s > 0``. With one or two axles,
    a free-rolling axle, or no accelerometer the passes are as before (reading 40, 38, 28).
    ``Params.driven_passes_causal = False`` (not a setting of the spec) leaves the rule out,
    the passes on the smoother's settings and without the causal-only rules, as the spec
    read before 762b2b1.
47. Step 3 rule 0b, free-rolling sensors that count spurious pulses (docs/fusion.md
    072004e), in the smooth (batch) branch only, after rule 0 and over its live axles
    (all of them counters here). ``m = max(5, round(1 / T))`` with Python's ``round``;
    the blocks are ``k = 1 + b m .. (b + 1) m`` while ``(b + 1) m <= N - 1``. "Every one
    of those axles has a mean increment above 1 pulse" is ``S_i / m > 1`` for every live
    axle, powered or not; ``median_{j != i}`` runs over every other live axle, powered or
    not (only the axle tested must be unpowered). The least-squares line is over the
    block's sample index ``0 .. m-1`` (any offset of the index gives the same residuals).
    The per-block ratios ``v_i / max(median_{j != i} v_j, 1e-3)`` and
    ``q_i S_i / median_{j != i} (q_j S_j)`` are formed first and their medians taken
    over the moving seconds. The thresholds are inclusive ("at least"), and so is "at
    least 20" moving seconds. Rule 0's proviso "with at least one axle left" is read for
    0b too: if every live axle were faulty, none is left out. The faulty axles are put
    back with ``state = 1`` (the rule's ``slip``), ``used`` false, ``left_out`` true,
    ``z_i = D``, raw ``q_i (n_i - n_i(0))`` and scale 1, and listed in
    ``extra["faulty"]`` as rule 0's are in ``extra["dead"]`` (both keys present whenever
    either rule left an axle out). The causal filter (``smooth=False``) has no such rule;
    it has its own, streaming rule 0b (reading 50).
48. Step 3 rule 5a, the train brakes by the accelerometer too (docs/fusion.md 5814947): a
    third condition beside reading 31's two (a braked rolling axle in state 2, the mean
    ``g_i`` over ``U(k)`` below ``-braking_accel``), and the rule fires only where all
    three hold. "and so is the accelerometer's over the last ``readmit_s``" is read as
    "is below ``-braking_accel``" (strict, as the first mean's "below"), the mean being
    the formula the spec writes, ``(1 / m) sum_{j = k-m+1 .. k} (f(j) - b(j))``: a plain
    sum in order of ``j`` of the raw accelerometer less ``b(j)``, then divided by ``m``.
    ``m = min(k + 1, readmit_n)`` with reading 1's ``readmit_n`` (``readmit_s`` is not one
    of the ``smoother_*`` settings, so the passes' value is the same). "F2's bias after
    sample ``j``" is F2's bias state after its sample ``j`` update (``f2.bias[j]``, the
    same value rule 6's ``b_a`` takes at ``ka``), per ``j``, not one bias for the window;
    with reading 46 it is F2 as it ran (the lag term where ``bias_track_s > 0``). Not the
    raw ``f`` clamped to any limits, not ``f`` less a constant bias, and not the backward
    pass's bias. The mean is computed at every sample of a log with an accelerometer
    (``extra["rail_accel"]``, NaN without one) and read only where the rule's other two
    conditions hold; it reads F2 alone, so it does not depend on rule 4, 5a or 5b of other
    samples. ``Params.braking_by_accel = False`` (not a setting of the spec) leaves the
    condition out, the rule as it read before 5814947.
49. Step 3 rule 5a, the accelerometer asked only where a free-rolling axle is used
    (docs/fusion.md e368db6): reading 48's third condition now reads "and, where ``U(k)``
    holds an unpowered axle, so is the accelerometer's over the last ``readmit_s``". The
    ``U(k)`` of those words is the rule's own, the used set at that sample as rule 4 left
    it (rule 3 over the axles with ``E_i(k)`` false), before 5a takes any axle out (and
    before 5b), as the other ``U(k)`` of the rule's first sentence ("a sample with ``U(k)``
    not empty", "the mean of ``g_i(k)`` over ``U(k)``"). "Holds an unpowered axle" is at
    least one axle of ``U(k)`` with ``powered`` false, as rule 3 and reading 46 read it
    (by rule 3 ``U(k)`` then holds unpowered axles only); where every axle of ``U(k)`` is
    powered (driven axles only, or a log whose free-rolling axles all left the used set at
    that sample) the rule fires on its other two conditions alone, as before 5814947,
    "whatever the accelerometer says" (``extra["rail_accel"]`` is still computed, and not
    read there). The test is per sample, not per log: a log with free-rolling axles whose
    ``U(k)`` falls back to driven ones at some sample does not ask the accelerometer
    there (the tests' ``_one_free_wheel_dips`` and ``_the_free_rolling_bogie_stops_counting``:
    3 and 11 samples where the free-rolling axles had left ``U`` now fire; a reading by
    the log, ``has_free``, would leave them as under reading 48). The other words of
    reading 48 are unchanged. ``Params.braking_accel_free_only
    = False`` (not a setting of the spec) asks the accelerometer of driven axles alone
    too, the rule as it read from 5814947 to e368db6.
50. Streaming rule 0b, the causal filter leaves out a free-rolling axle its own jitter
    check flags (docs/fusion.md f9cd80e; :func:`streaming_jitter`, ``causal_filter``'s
    ``leave_out``), in ``fuse(smooth=False)`` (``smooth=False``) only; Step 3 keeps its
    rule 0b (reading 47). The check: over every axle of the file (all counters here; at
    least two, else no check), counted from the first row (reading 14), whatever the
    fusion does, a left-out axle included, so its judgements are made from the counts
    before the filter runs. Its seconds are reading 47's blocks (rows ``1 + b m .. (b +
    1) m``, ``m = max(5, round(1 / T))``, Python's ``round``), a moving second where
    ``S_i / m > 1`` for every axle; the window is the last 300 moving seconds (a 301st
    drops the oldest); a judgement is made at the ``c``-th moving second where ``c >=
    120`` and ``c`` is a multiple of 20 (the 120th, 140th, ...), at the row ``r = (b +
    1) m`` that ends it, over the window (so always at least 20 seconds), with reading
    47's ratio, own jitter and over-read (per-second ratios first, then medians over the
    window; ``median_{j != i}`` over every other axle). An axle is *flagged* at a
    judgement when its ratio is at least 2 and its own jitter at least 0.25 pulse^2
    (inclusive), powered or not; the over-read is not part of the flag (the spec names
    ``checks.OVER_READ`` for the leaving out alone). "Three judgements in a row" are
    three consecutive judgements (one where it is not flagged resets the count); at the
    third the axle is warned of, once (``extra["jitter_warnings"]``: ``(axle, r,
    over_read)`` in order), and never again, so an axle warned of while powered or with
    an over-read below 0.01 is never left out later. It is left out when unpowered, its
    over-read at that judgement at least 0.01 (inclusive; either way since reading 54),
    at least one other axle not
    yet left out by this rule (several at one judgement: in axle order, each counting the
    ones before it as out), and the log has a row ``r + 1`` (a warning at its last row
    leaves nothing out and reports nothing faulty). From row ``k = r + 1`` on, before
    rule 1 of that row: the fusion's axles are the others, and every rule of Step 2 that
    reads the axles reads them alone: ``has_free``, the powered and unpowered lists (the
    witness, the free-rolling common mode), ``q_max`` (the base of the bounds), the
    majorities' ``n``, the common mode's ``n_axles >= 2``, means and spreads, rule 2b's
    ``R`` and ``G``, rule 6's ``min/max`` of ``e_i``, ``u_i``, ``gate_i``; their ``s_i =
    1``, ``Asum_i = Bsum_i = 0``; ``U(k-1)`` is read without ``j`` (empty if ``j`` was
    all of it: rule 1's target is then ``Ap``, rule 2's cross errors ``c_i = e_i``, no
    leak for ``j``; ``coast`` is still 0, so no relock); everything else (``D, V, A, P,
    Ap, b, nb, m_i, agree_i, candidate_i, h, h_c``, the coast's record, ``C_hi``) as it
    was; ``C_lo += max(0, D(r) - median_{i != j} y_i(r))`` over the axles still in
    (docs/fusion.md after f9cd80e: ``D(r)``, the fused distance after row ``r``, where
    f9cd80e read ``y_j(r)``),
    once per axle left out, before row ``r + 1``'s rules (so row ``r + 1``'s bounds
    show it). Axle ``j`` from row ``r + 1`` on: ``state = 1``, ``used``, ``candidate``
    and ``anomalous`` false (``left_out`` true), ``why`` 0, ``s_j = 1`` (the final scale
    too), so rule 8 moves ``z_j`` with ``D(k) - D(k-1)``; raw distance its own count.
    ``extra["faulty"]`` lists the axles left out (the key only when there is one),
    ``extra["faulty_from"]`` maps each to its first row left out (``r + 1``, the row the
    warning names). "With or without the accelerometer as then in force": the reference
    has no accelerometer sign check, so the accelerometer stays. ``Params.streaming_faulty
    = False`` (not a setting of the spec) leaves nothing out (the warnings are still
    recorded), the causal filter as it read before f9cd80e.
51. Step 3 rule 7, the reference against the driven axles (docs/fusion.md 0344aa7, which
    replaced a5de452's reading: ``s_d`` was the median of the driven axles' F1 scales and
    both bounds widened, the upper by ``s_d - 1 - CREEP`` past ``REFERENCE_SPLIT + CREEP``;
    the spec now reads the driven axles' counts against the free-rolling axles' over 50 m
    spans, because F1's scale of a driven axle 2 % below the reference hardly learns, and
    widens the lower side only; :func:`reference_spans`, :func:`driven_factor`,
    :func:`reference_split`): in the smooth (batch) branch only, over the axles the
    smoother runs on (rule 0's and 0b's left out; all of them counters here) that counted
    at all: an axle whose counted distance ``y_i(k) - y_i(0)`` is 0 at every sample is
    left out (rule 0 keeps such an axle where no axle counts more than 10 m; here it is
    out whatever the others count). It applies where at least one of those is free-rolling
    (``powered`` false) and at least one driven (``powered`` true: reading 11's plain
    bool, so the spec's "``powered`` not false" is ``True``; the tests' mapping turns the
    library's ``None`` into ``False``, and the tests of this rule declare every axle).
    ``r(k)`` is the mean over the free-rolling ones of ``y_i(k) - y_i(0)`` (the counted
    distance, m), ``R(k)`` its running maximum ``max_{j <= k} r(j)``. The span edges are
    ``e_0 = 0`` and, for ``m = 1, 2, ...`` while some sample reaches it, ``e_m`` the first
    sample ``k`` with ``R(k) >= 50 m`` (inclusive; ``r(e_m) = R(e_m)`` there); two marks
    reached at the same sample give an empty span. The spans are ``[e_{m-1}, e_m]``, and
    none after the last edge: "where ``r(k)`` first reaches each multiple of 50 m" reads as
    the sample each span ends at, so the rest of the log, which reaches no mark, is no
    span (the factor check's "50 m spans"); the 25 m test then drops the empty spans of a
    step past two marks and a span after a step far past its mark. (The other reading, the
    rest a span too where ``r`` counts 25 m over it, was this reference's first: it gave
    ``s_d`` 0.9804202 for the engine's 0.9804243 on the over-reading log of the tests, 30
    spans for 29, and matched the engine on shorter and longer runs only where the rest
    counted less than 25 m; the spec does not say, and this reference now reads it as the
    engine does, which the words hold at least as well: a point for the spec to settle.)
    A span's count of an axle is ``y_i(k1) - y_i(k0)``, of ``r`` ``r(k1) - r(k0)``. The spans kept
    are those whose ``r`` count is more than 25 m (strict, since docs/fusion.md said so at
    streaming rule 7; "at least" before); with fewer than 4 kept the
    rule does not apply (``s_d`` NaN). A driven axle "counted in" a kept span where its
    count over it is greater than 0; its factor is the median (:func:`median`: of an even
    count the mean of the middle two) of its count over ``r``'s over those spans (NaN, and
    not in ``s_d``, where it counted in none of them: the 4 spans are the log's, not each
    axle's); ``s_d`` is the median (the same :func:`median`) of the driven factors that
    are not NaN (NaN where none is). ``REFERENCE_SPLIT = 0.01`` is a constant, not
    ``circumference_tolerance`` nor any setting (a5de452's ``CREEP`` is gone: nothing reads
    it now). The test is made in floating point as written, inclusive: ``1 - s_d >=
    REFERENCE_SPLIT`` widens the lower bound by ``(1 - s_d) |D(k)|``, ``D(k)`` rule 6's
    distance of the same sample, at every sample ``k = 0 .. N-1`` (0 at ``k = 0``), after
    ``base``, ``C_lo`` and ``open``; the upper bound never widens by this rule. At the
    threshold's decimal value the floats decide: ``s_d = 0.99`` widens (``1 - 0.99`` is
    0.010000000000000009), the next float up does not, a tie two implementations may
    decide differently (as reading 13's), which the tests avoid on logs. Nothing but the
    lower bound changes (the distance, speed, states, scales and the upper bound are
    identical with the rule and without it). ``extra["driven_scale"]`` holds ``s_d`` (NaN
    where the rule does not apply), ``extra["driven_factors"]`` the factor of each of the
    smoother's axles (NaN for a free-rolling one, one that never counts, one that counted
    in no kept span, and for every axle where the rule does not apply),
    ``extra["reference_spans"]`` the kept spans as ``(k0, k1)`` pairs, ``extra["split_lo"]``
    the factor applied (0.0 where the bound does not widen), ``extra["split_warnings"]``
    the warning as ``("lo", factor)`` (empty: no warning); the causal filter
    (``smooth=False``) has none of these keys. ``Params.reference_split = False`` (not a
    setting of the spec) leaves the widening out (``s_d`` and the factors still recorded,
    the factor 0.0), the bounds as the spec read before a5de452. With 3852e4e the spans
    needed are 20 (``SPAN_COUNT``: 1 km), and a driven axle has a factor only where it
    counted in at least that many of them (the spec's "(at least 20)"); the rest of the
    log after the last mark is no span, as read above.
52. Streaming rule 7, the lower bound holds the driven axles' reading (docs/fusion.md
    86c6a30; :func:`streaming_share`), in ``fuse(smooth=False)`` (``smooth=False``) only;
    Step 3 keeps its rule 7 (reading 51) and its passes have none. The check reads the
    measured distances rule 0b's check reads (reading 50: ``y_i = q_i n_i`` from the first
    row, reading 14), from the counts alone, so its judgements are made before the filter
    runs and applied to its output rows. "The axles still in the fusion" are every axle
    but those streaming rule 0b left out (``leave_out``); unlike reading 51, an axle that
    never counts stays in (the spec: "a free-rolling axle that never counts drags ``r``
    down"). "With both kinds": at least one unpowered and one powered axle among them,
    else ``w = 0`` for good. ``r(k) = sum(y_i(k) for i in F) / |F|`` (Python's ``sum`` in
    axle order), ``R`` its running maximum from ``k0`` (``R(k0) = r(k0)``), mark ``j`` the
    float ``R(k0) + 50.0 * j``, edge ``e_j`` the first row ``k >= k0`` with ``R(k) >=``
    mark ``j`` (inclusive); several marks at one row give empty spans (``ref_j = 0``, not
    counted); the ``y_i`` are not counted afresh from ``k0`` (only their steps over spans
    are read, and the marks from ``R(k0)``). The 25 m test is strict, ``ref_j > 25`` as the rule writes it; Step 3's (reading
    51) read "at least 25 m" until docs/fusion.md said "more than 25 m", as the engine
    had always counted: the two parted only at exactly 25 m. A driven
    axle's factor needs its step ``> 0``; ``f_i`` needs at least 20 factors (inclusive; no
    other count of spans); medians by :func:`median`. Judged at every row ``r`` with ``r %
    m == 0``, ``m <= r <= N - 1`` (``m = max(5, round(1 / T))``, Python's ``round``),
    moving second or not, over the spans whose later edge is at a row ``<= r`` (an edge at
    ``r`` itself included: row ``r``'s Step 2 and its edge come before the judgement).
    No ``f_i`` at all: ``w`` as it was (0 before the first judgement and after a restart).
    ``w = 1 - s_d`` where ``1 - s_d >= REFERENCE_SPLIT`` in floating point as written
    (inclusive, reading 51's :func:`reference_split`), else 0.0, in force from row ``r + 1``
    through the next judgement's row. At every row with ``w > 0``: ``lo = lo - w |D(k)|``,
    after Step 2's ``base``, ``C_lo`` and open width, ``D(k)`` the filter's distance of
    that row; Step 2's record, the upper bound and every other output unchanged. The
    warning names the row ``r`` of the first judgement with ``w > 0`` (the judgement's
    row; its ``w`` in force from ``r + 1``), once per log (a later one after a restart is
    not warned again); a judgement at the last row is made and may warn, widening nothing.
    Rule 0b leaving an axle out after row ``r`` (``leave_out`` value ``r + 1``; several at
    one judgement: one restart): no judgement at ``r``; from row ``r + 1`` the check starts
    afresh with the axles then in (``F``, ``P``, ``R(k0)``, edges and factors anew, the
    factors before forgotten), ``w = 0`` from that row. ``extra["shares"]`` holds ``w`` per
    row, ``extra["reference_judgements"]`` every judgement as ``(r, s_d, w)`` (``s_d`` NaN
    where no axle had 20 factors), ``extra["reference_share"]`` the changes of ``w`` as
    ``(r, w)`` (``r`` the judgement's row, or the last row before a restart; ``w`` in
    force from ``r + 1``), ``extra["reference_warning"]`` the warning's row (None: none).
    ``Params.streaming_reference = False`` (not a setting of the spec) leaves the widening
    out (the judgements still recorded), the causal filter as the spec read before 86c6a30.
53. Step 2 rule 7's tolerance on driven axles only (docs/fusion.md 467b85d;
    :func:`tolerance`): ``base = bound_pulses * q_max + tol * D``, ``tol =
    circumference_tolerance`` where ``has_free``, else ``tol =
    driven_circumference_tolerance`` (a setting of the spec, ``Params`` [0.01], mapped from
    the library's ``FusionSettings`` of the same name). ``has_free`` is the one the other
    rules read: by the axles the filter runs on, not by ``U(k)`` (a free-rolling axle out
    of the used set at a sample, or one that never counts, keeps ``circumference_tolerance``
    where it is among them). ``D`` is the whole distance of the row (``D(k)``, not what was
    run since the tolerance changed): where the tolerance changes, ``base`` changes by
    ``(tol_new - tol_old) D`` at once. In the causal filter (``fuse(smooth=False)``):
    over every axle of the file at ``k = 0`` (it has no rule 0, so a free-rolling axle that
    never counts keeps ``circumference_tolerance`` there until streaming rule 0 holds it
    dead, reading 55); after streaming rule 0b leaves
    the last free-rolling axle out after row ``r``, ``has_free`` is false from row ``r + 1``
    on (reading 50's "before rule 1 of that row"), so row ``r + 1`` is the first row whose
    bounds take ``driven_circumference_tolerance`` and rows ``0 .. r`` keep theirs. In Step
    3: rule 7's bounds take ``base(k)`` as in Step 2, ``has_free`` over the axles the
    smoother runs on (rules 0 and 0b's left out): a log whose only free-rolling axles are
    dead (rule 0) or faulty (rule 0b) is driven only in Step 3, ``tol`` the driven one at
    every sample (``k = 0`` too, where ``D = 0``); the passes F1, F2, B read the same
    ``has_free`` (their bounds are read by nothing, reading 5). Nothing else reads ``tol``:
    ``q_max`` (reading 50), ``C_lo``, ``C_hi``, the open widths, Step 3 rule 7's reference
    split and streaming rule 7's ``w |D|`` (after ``base``) are as before, the distance,
    speed, states and scales unchanged; the upper and lower bounds move by the same
    ``base``. There is no switch: ``Params(driven_circumference_tolerance=
    circumference_tolerance)`` is the rule as the spec read before 467b85d.
54. Streaming rule 0b, a free-rolling sensor that reads less is left out too
    (docs/fusion.md 2a7242d; :func:`streaming_jitter`, ``causal_filter``'s ``leave_out``
    and ``leave_out_state``): reading 50 as it was, except three things. (a) The leaving
    out's over-read test is "at least 0.01 either way", ``abs(over_read) >= 0.01`` with
    ``checks.OVER_READ`` 0.01, inclusive at both ends (``+0.01`` and ``-0.01`` leave out;
    ``abs`` is exact in floating point, so this is ``over_read >= 0.01 or over_read <=
    -0.01``); the over-read is reading 50's (rule 0b's median ratio less 1, the same
    float), and the flag (ratio and own jitter) is unchanged, so the warnings are the same
    as before; only which warned axles are left out changes. An over-read of exactly 0
    (or any ``|over_read| < 0.01``) leaves nothing out, so "positive"/"negative" of the
    state is never asked of 0. (b) At the leave-out, before row ``r + 1``'s rules, beside
    reading 50's ``C_lo += max(0, D(r) - M)``, ``C_hi += max(0, M - D(r))``, the same
    ``M = median_{i != j} y_i(r)`` over the axles still in the fusion (``j`` and those
    left out before it excluded; several at one judgement: each in axle order with the
    then-remaining axles, as reading 50), ``D(r)`` the fused distance after row ``r``;
    both terms every time (at most one is non-zero), whatever the sign of ``j``'s
    over-read ("``C_lo += ...`` and ``C_hi += ...``, once": the rule does not tie the
    terms to the sign). Reading 50's "everything else (..., ``C_hi``) as it was" now
    excepts ``C_hi`` too. (c) Axle ``j`` from row ``r + 1`` on: ``state = 1`` where its
    over-read at the warning's judgement was positive (``> 0``), ``state = 2`` where
    negative (``< 0``), at every row after (not re-judged row by row); ``used``,
    ``candidate``, ``anomalous`` false, ``why`` 0, ``s_j = 1`` and its distances as
    reading 50. The sign read is the warning's own over-read, the one ``extra
    ["jitter_warnings"]`` records. The spec also rewrites Step 3 rule 0b's sentence ("and
    one that reads 1 % less too (Streaming, below)"), which names the streaming rule only:
    Step 3 rule 0b (reading 47) is unchanged and the batch keeps a sensor that reads less
    (``test_sensors_that_read_less_or_drive_are_not_faulty``). ``Params.streaming_under_read
    = False`` (not a setting of the spec) leaves out over-reading axles only, in state 1,
    and widens ``C_lo`` alone, the rule as the spec read from f9cd80e to 2a7242d.
55. Streaming rule 0, dead sensors (docs/fusion.md 68e7eb2, amended f076da9 and 6bae57c;
    :func:`streaming_dead`, ``causal_filter``'s ``dead_from``), in ``fuse(smooth=False)``
    only, with at least two axles (all counters here); Step 3 keeps its rule 0 and rule
    10's ``dead`` is unchanged. The judgements are made from the measured distances ``y_i
    = q_i n_i`` (reading 14) alone, so before the filter runs, and applied from row ``r +
    1``.
    (a) Judgement rows: ``r = m, 2m, ..`` with ``r <= N - 1``, ``m = max(5, round(1 /
    T))`` (Python's ``round``), moving second or not. "The fusion's axles" at row ``r``
    are those rule 0b has not left out by then: an axle rule 0b judges at the same row
    ``r`` (left out from ``r + 1``) is still one of them, since rule 0's judgement comes
    first. ``c_j`` is updated at the judgement rows only and for the fusion's axles only,
    "counted since" is ``y_j(r) != y_j(c_j)`` (exact; the floats ``q_j n_j``), and the
    whole vector ``y_i(c_j)`` over every axle is kept with it. "More than half" is ``2 ran
    > len(others)``, ``|y_i(r) - y_i(c_j)| > 10`` strict. "As they were before this row's
    judgements" is read as before every change of the row, revivals too: an axle alive
    again at ``r`` is not among the others not dead at ``r`` (nor judged there, its ``c_j =
    r``); an axle already dead and not alive again is not judged (it stays dead). A
    judgement at the last row is made (and may warn) but changes nothing.
    *Out* (6bae57c; f076da9's per-row braking test, which put every dead axle back into
    Step 2's parameters while the train braked, is gone). The braking test is made at
    every judgement row ``r >= 4m`` (none before: the train does not brake there) and kept
    per row: over the fusion's axles at ``r`` not dead before this row's judgements (read
    as (a)'s "before": before every change of the row, so an axle alive again at ``r`` is
    not among them though it counted there; the other reading takes it in) that counted
    at ``r`` (``c_i = r``, after this row's updates of ``c``; none: it does not brake),
    the train brakes where :func:`median` (of an even count the mean of the middle two) of
    ``(y_i(r) - y_i(r - m)) - (y_i(r - 3m) - y_i(r - 4m))`` (evaluated as written; ``y_i(0)
    = 0``) is below ``-3 braking_accel (m T)^2`` (strict; ``Params.braking_accel``, the
    setting ``braking_accel_mps2``). "The train braked at ``c_j``" is that row's test
    (``c_j = 0`` or ``c_j < 4m``: it did not). An axle newly judged dead at ``r`` is out
    from row ``r + 1`` where ``c_j = 0`` or the train did not brake at ``c_j``; else it is
    *held* (dead, taken as standing, but in the parameters). "Stayed dead through a
    judgement row at which the train stood": a judgement row ``r'`` later than the one it
    was judged at (dead before and after ``r'``'s judgements; its own judgement row does
    not count even where the train stands there, the one new choice here: "stayed dead
    through" asks it to be dead before the row), at which no fusion axle not dead after
    ``r'``'s judgements has ``c_i = r'`` (vacuously so, should none be left). It is then
    out from the row after the first later judgement row ``r''`` at which the train moves
    (some such axle has ``c_i = r''``; one alive again at ``r''`` is such an axle) where it
    is still dead after ``r''``'s judgements (it counting again at ``r''`` makes it alive,
    never out). Out stays while dead; an axle alive again is no longer out, its standing
    forgotten, and if it dies again it is judged afresh from its new ``c_j``. Only dead
    axles are out; rule 0b's leave-out takes an axle out of the fusion (so of the
    parameters) whatever rule 0 says.
    (b) Which rules read a dead axle: literally only those the rule names. ``standing_i``
    is true (so ``anomalous_i``, ``state_i = 2`` by ``w = -1``, ``agree_i = 0``, never a
    candidate; ``why`` the first reason that holds, ``WHY_STANDING`` unless a gate or
    limit fires first), it is not in rule 2b's ``R`` nor its ``G`` nor rule 6's on-line
    test, and "Step 2 takes it as standing" is read in the free-rolling common mode's "no
    unpowered axle stands" as well (the one other place Step 2 asks whether an axle
    stands). f076da9 settled ``G``: at 68e7eb2 it read "every axle (of all)", and this
    reference took a dead axle into it as written (a relock with ``V_r`` within a gate of
    a dead axle's ``u_i``, the train standing, made it adhered and a candidate at that
    row); the amendment names ``G`` beside ``R`` ("a relock does not take it back"), so a
    dead axle is in neither (``test_a_relock_does_not_take_a_dead_axle_back``: both
    locked free-rolling wheels dead at the stop's relock). Step 2's parameters
    ``has_free``, ``q_max`` and rule 7's ``tol`` (reading 53) are over the fusion's axles
    not out (6bae57c; all of the fusion's, should every one be out: the majority never
    makes that, rule 0b could), held dead axles included; recomputed at each row where
    the out set changes and at each rule 0b leave-out. ``has_free`` is the one
    every rule of Step 2 reads (the stand-ins' gain, the common mode, the witness, rule
    1's reference in ``U``), as before. Everything else reads the fusion's axles, dead
    ones included, out or held, as written: the majorities' ``n`` and ``u_i`` (the dead axle's
    observer speed as it is), the common mode's every-axle tests, means and spread,
    ``n_axles >= 2``, the powered and unpowered lists of the braking witness and the
    free-rolling common mode, rule 4's leak (a dead axle in ``U(k-1)`` leaks once), rule
    6's ``min/max`` of ``e_i`` and ``u_i``, rule 8. An axle alive again is tested as any
    other (``agree_i`` from 0, its scale as it was: a non-candidate learns none), taken
    back after ``readmit_n``.
    (c) The restart ("some axle judged dead at row ``r`` has ``c_j = 0``": newly judged at
    ``r``): row ``r``'s output stays as it was; before row ``r + 1`` every ``s_i = 1`` and
    ``Asum_i = Bsum_i = 0``, then over the fusion's axles ``candidate_i`` = not dead,
    ``agree_i = readmit_n`` (dead: 0), ``m_i = 0``; ``U`` by rule 3, ``V`` the mean of
    ``v_i(r)`` over ``U`` (no ``max(0, .)``, as at ``k = 0``), ``P = V``, ``A = Ap = 0``,
    ``b = f(r)`` (0 without an accelerometer), ``nb = 1``, ``coast = 0``, ``h = h_c = 0``,
    ``on_line`` false; ``D = M`` by :func:`median` over the fusion's axles not dead (held
    ones left out too, as written); ``lo(r)``, ``hi(r)`` are the causal filter's own rows
    (before streaming rule 7's ``w |D|``), ``lo_0, hi_0 = M -/+ (bound_pulses q_max + tol
    M)`` with "the new parameters" those in force from row ``r + 1``, after row ``r``'s
    out set (settled in 6bae57c's words as this reference read f076da9's; the axle that
    restarts never counted, so it is out, while another dead axle may be held) (no open
    width: ``coast = 0``), ``C_lo = max(0, lo_0 - lo(r))``,
    ``C_hi = max(0, hi(r) - hi_0)``. Row ``r + 1`` then reads ``V(k-1)``, ``A(k-1) = 0``,
    ``P(k-1)`` and ``D(k-1) = M`` of the restart. Rule 8 is not Step 2's record: ``z_i``
    carries on, its ``dD(k) = D(k) - D(k-1)`` of the output rows, so a non-candidate's
    ``z_i`` takes the restart's jump ``M - D(r)`` at ``r + 1``. The run's counters
    (``extra["witnesses"]`` etc.) carry on. A later restart (another axle that never
    counted, judged later) is made the same way.
    (d) The warning: the first judgement of each axle dead, ``extra["dead_warnings"]`` as
    ``(axle, r, ran, others)`` (how many of the others ran 10 m, of how many); also
    ``extra["dead_judgements"]`` (every judgement that changed the dead set or restarted,
    ``(r, dead after it, restart)``), ``extra["dead_rows"]`` (per axle and row),
    ``extra["dead_out"]`` (per axle and row: out of Step 2's parameters) and
    ``extra["dead_restarts"]`` (the rows ``r``); :func:`streaming_dead`'s changes are
    ``r + 1 -> (dead, restart, out)``. The reference has no accelerometer sign check,
    so "with or without the accelerometer as then in force" keeps it.
    ``Params.streaming_dead = False`` (not a setting of the spec) leaves the rule out of
    Step 2 (the judgements still recorded), the causal filter as the spec read before
    68e7eb2; ``Params.streaming_dead_held = False`` makes every dead axle out from the
    row after its judgement (the parameters those of the axles not dead, as at 68e7eb2),
    and ``Params.streaming_dead_in_relock = True`` takes a dead axle into ``G``: both
    together the rule as this reference read it at 68e7eb2. Seen while writing this (not
    a reading): the engine (``fuse(smooth=False)``, main at 6bae57c) agrees with this
    reference exactly (states, used, distance, speed, bounds) on the tests' logs (a)-(c)
    and a new (e) (a free-rolling sensor that stops as the train brakes, held, then out
    from the row after the judgement at which the train moves again after the stop), the
    quick hypothesis sweep, the locking free-rolling wheels of the relock test (held to
    the log's end at the stop) and railsim ``freight-brake-lock`` seed 11 without its
    accelerometer (slow). On (a)-(c) every dead axle is out at once (never counted, or
    died at cruise): bit for bit as at 68e7eb2, 0.03, 1.9 and 0.02 m at the end again
    (f076da9: 8.2, 6.8, 8.1 m over); on (e) 1.25 m short against 0.60 m with every dead
    axle out; on ``freight-brake-lock`` 11 the locked ax3, dead at row 17700, is held to
    the end (the witness fires once): 2.89 m over, against 17.17 m short with every dead
    axle out and 14.30 m short under f076da9.
56. Step 2 rule 2, the sticky rest (docs/fusion.md a1df02e; ``Params.standstill_turn_m``,
    the setting ``standstill_turn_m`` [0.3 m]), in every pass of Step 2: the causal filter
    alone and Step 3's F1, F2 and B (the spec scopes it nowhere). The text defines neither
    ``D_z`` nor rest's ``z_i``, nor how a rest ends (rule 2's "At rest" sentence reads as
    before); read as the commit's title ("at rest until half of the axles turn") and
    ``turning_i``'s "the distance at which half of them end the rest" say. The train comes
    to rest at a sample ``k >= 1`` where it was not at rest at ``k-1``, ``P_pred <
    low_speed`` (rule 1's) and it stands still (the majority of this sample); it keeps
    ``D_z = D(k-1)`` (a streaming restart's ``M`` at its row ``r + 1``) and ``z_i =
    d_i(k-1)`` for every axle (``z_rest`` here: not rule 8's ``z_i``). At rest at ``k-1``
    it stays at rest unless ``2 n_turned >= n``, ``n_turned`` the fusion's axles with
    ``|d_i(k) - z_i| > standstill_turn_m + q_i`` (strict), ``n`` the majorities' (the
    fusion's axles, dead ones included); at that sample it is not at rest, and the entry
    is tested again from ``k + 1`` (not at the exit's sample; the entry's sample is not
    tested for the exit). A streaming restart ends a rest (Step 2 as at ``k = 0``). At
    rest ``P_pred = 0``, ``Ap = 0`` as before, ahead of the gates, the common mode and the
    witness, which may still move ``P_pred`` while the train rests (kept literally);
    ``c_i = e_i`` (after those); ``turning_i`` strict, the last reason of
    ``anomalous_i`` (``WHY_TURNING``; ``w = 1`` after standing's ``-1``). Rule 5: the
    means first, then the at-rest ``dD`` and ``V`` at the paragraph's place, after the
    creep, the bias and the tracker have read the means (``Params.rest_before_tracker``
    takes them right after the means instead: the other reading of "once ``V`` and ``A``
    are taken as above"); both medians over the fusion's axles ("over every axle", dead
    ones included) by :func:`median`, with ``s_i`` in force at the sample and ``u_i =
    v_i(k) / s_i``; ``dD = (D_z + med) - D(k-1)`` evaluated in that order. The scales
    learn nothing at rest (nor are ties counted there). Rule 6: after the coast's clamps
    and widenings (which read the coast's ``V``), ``dD`` and ``V`` are rule 5's at rest,
    and ``P = V`` that ``V``. Step 3's own rules 5-7 keep their means (rule 5's "as in
    rule 5 of Step 2" names the means; Step 3 has no rest of its own): the rule reaches
    the batch through the passes' states and candidates only. ``extra["at_rest"]``,
    ``extra["turning"]`` and ``extra["rests"]`` of the causal filter record it;
    ``Params.sticky_rest = False`` (not a setting of the spec) leaves it out, the filter as
    the spec read before a1df02e. Seen while writing this (not a reading): a rest now
    outlasts the start of a train, ``P_pred`` held at 0 and the gates at about 0.4 m/s
    (``low_speed_gate``) until half of the wheels have turned 0.35 m, which a start above
    some 0.23 m/s^2 passes first (``v^2 = 2 a x``); where rule 2's common mode does not
    then take the prediction to the wheels (one axle; a dead or locked axle beside them;
    wheels apart by more than a gate) every turning wheel is ``fast_i`` at the start and
    left out, and the coast that follows the rest keeps ``Ap = 0``. Twelve reference-only
    tests written before a1df02e (16 cases) fail so, every one passing with
    ``Params.sticky_rest = False`` (e.g. ``TRIP``'s clean single axle: the causal filter
    3.58 m off, the smoother 0.25 m; the ``dead`` scenario's free axle beside a dead
    driven one, whose rest moves by the mean of the two, 7.99 m causal).
57. Step 2 rule 2's rest as amended (docs/fusion.md 8e8087a, 1620312), in place of 56 where
    they differ; ``Params.sticky_rest`` and ``rest_before_tracker`` are gone. *Stands*
    (``P_pred < low_speed`` and it stands still: ``P_pred = 0``, ``Ap = 0``) is tested at
    every sample, at rest or not; *at rest* exists only with three or more axles (``n``
    the fusion's axles, dead ones included; with one or two, Stands alone, the filter as
    before a1df02e), entered where Stands holds and the train was not at rest at ``k-1``
    (``D_z``, ``z_i`` as 56), left by 56's ``2 n_turned >= n``. At rest, after Stands:
    ``Ap = 0``, ``P_pred = max(0, median_i u_i)`` over the fusion's axles (the gates, the
    common mode and the witness read it as written), ``c_i = 0``; rule 5 takes the at-rest
    ``dD`` and ``V`` right after its means (``A`` the mean), so the creep, the bias (its
    lag term too) and the scale gate read them, the tracker takes ``P = V``, the scales
    learn nothing; rule 6 as 56 (``A = A_pred``). The chattering sensor of the new test is
    now left out by ``turning_i`` alone (its drift mean no longer fed at rest).
58. Step 3 rule 0c, dead spans (docs/fusion.md b97d348; :func:`dead_spans`, the passes'
    ``span_dead``): each counter's maximal silent run ``[a, b]`` (``1 <= a``) over which
    more than half of the others ran more than 10 m is dead in F1, F2 and B (reversed),
    read as streaming rule 0's dead axles (standing, not in ``R`` or ``G``), ``has_free`` per
    sample in rules 1, 2 and 5 (rule 7's ``tol`` keeps the log's), a dead axle at a pass's
    first sample started as streaming rule 0's restart starts one; the causal filter alone
    unchanged. ``extra["dead_spans"]`` ``(i, a, b)`` and ``extra["dead_span_rows"]`` of the
    smoother, ``extra["span_dead"]`` of each pass; ``Params.dead_spans = False`` (not a
    setting of the spec) leaves the rule out.
59. Step 2 rule 2's rest and Step 3 rule 0c as amended (docs/fusion.md f32e200, a35ab06):
    (a) at rest ``P_pred = max(0, med_i u_i)`` and ``Ap = clamp(med_i g_i, -d_max,
    a_max)``, ``med`` the lower median (:func:`lower_median`, the ``ceil(n/2)``-th smallest)
    over the fusion's axles, rules 5 and 6's at-rest ``dD``, ``V`` the same ``med``
    (``Params.rest_accel`` False: ``Ap = 0`` and the mean of the middle two, as before).
    (b) at rest, right after ``candidate_i`` (before rule 2b and rule 3), an axle with
    ``|x_i - med_j x_j| > q_i + q_max`` (strict; ``x_i = (d_i(k) - z_i) / s_i``, ``q_max``
    the fusion's parameter) is no candidate, state and ``agree_i`` kept
    (``Params.rest_off_median`` False leaves it out). (c) rule 0c's ``has_free`` reads
    the unpowered axles not *out* (:func:`dead_span_outs`; the passes' ``span_out``,
    ``extra["dead_span_outs"]``): a span is out from ``a`` unless streaming rule 0's
    braking test holds at ``a - 1`` over the other counter axles, then from the first
    ``s`` at which one of them counts after a span sample ``t >= m`` none had counted over
    the second before, never if none; dead as before (``Params.dead_span_braking`` False:
    every span out from ``a``).
60. At rest at ``k-1`` rule 1's ``target`` is 59's ``med_i g_i`` and ``Ap`` follows it (70ee100).

``extra["why"]``, ``extra["e"]``, ``extra["gate"]`` of the causal filter record rule 2's
reason (``WHY_*``), error and gate per axle and sample, to read a disagreement.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import solve_discrete_are

ADHERED, SLIP, SLIDE = 0, 1, 2
#: extra["why"] of the causal filter: the first of rule 2's reasons that holds
WHY_FAST, WHY_DRIFT, WHY_LIMIT, WHY_STANDING, WHY_TURNING = 1, 2, 3, 4, 5
#: Step 2 rule 5 learns the scales only while the train moves: ``dD > 1e-9`` m
SCALE_STEP_M = 1e-9
#: ``dD`` within this (m) of SCALE_STEP_M makes rule 5 a tie that rounding decides
SCALE_TIE_M = 1e-12
#: Step 3 rule 6, driven wheels under traction: half the window (s) of the bridge's rise
#: and of the driven wheels' counted mean speed (``TRACTION_HALF_S`` of docs/fusion.md)
TRACTION_HALF_S = 0.5
#: Step 3 rule 7, the reference against the driven axles: the split of the driven axles'
#: factor from 1 beyond which the free-rolling reference may over-read
#: (``REFERENCE_SPLIT`` of docs/fusion.md), and the factor check's spans it reads the
#: factors over: every ``SPAN_M`` of the free-rolling axles' mean count, kept where that
#: counts more than ``SPAN_MIN_M``, at least ``SPAN_COUNT`` of them (docs/fusion.md
#: 3852e4e: 20, 1 km), and at least as many counted in by each driven axle with a factor
REFERENCE_SPLIT = 0.01
SPAN_M = 50.0
SPAN_MIN_M = 25.0
SPAN_COUNT = 20
#: streaming rule 0: an axle that gave no pulse while more than half of the others ran
#: more than this (m) is dead (``DEAD_MOVE_M`` of docs/fusion.md)
DEAD_MOVE_M = 10.0


@dataclass(frozen=True, kw_only=True)
class Params:
    """The settings of docs/fusion.md under the spec's own names (defaults in brackets there)."""

    jerk_rate_std: float = 1.0
    speed_gate: float = 0.1
    speed_gate_ratio: float = 0.02
    speed_gate_pulse_s: float = 0.5
    drift_time_s: float = 5.0
    drift_gate: float = 0.03
    drift_gate_ratio: float = 0.005
    readmit_s: float = 1.0
    bias_time_s: float = 10.0
    scale_prior_m: float = 200.0
    max_scale_deviation: float = 0.02
    bound_pulses: float = 2.0
    circumference_tolerance: float = 0.003
    #: rule 7's tolerance where the fusion has driven axles only (reading 53)
    driven_circumference_tolerance: float = 0.01
    speed_uncertainty: float = 0.05
    accel_uncertainty: float = 0.05
    coast_accel_ratio: float = 0.25
    leak_s: float = 0.5
    creep_ratio: float = 0.01
    brake_creep_ratio: float = 0.01
    track_time_s: float = 2.0
    accel_margin: float = 0.5
    grade_accel: float = 0.4
    braking_accel: float = 0.1
    standin_ratio: float = 0.2
    island_s: float = 15.0
    anchor_s: float = 2.0
    jerk_limit: float = 2.0
    low_speed: float = 1.0
    low_speed_gate: float = 0.2
    relock_s: float = 3.0
    standing_speed: float = 0.05
    rolling_speed: float = 1.0
    #: Step 2 rule 2, at rest: the train is at rest until half of its axles have turned
    #: more than this (plus a pulse) since it came to rest; a wheel that turns twice as far
    #: while it rests is left out (reading 56)
    standstill_turn_m: float = 0.3
    accel_track_ratio: float = 0.5
    smoother_accel_track_ratio: float = 0.1  # accel_track_ratio in Step 3's passes
    max_coast_s: float = 3.0  # the causal filter alone (Inputs)
    smoother_max_coast_s: float = 10.0  # max_coast_s in Step 3's passes
    runaway_coast_s: float = 15.0  # rule 2b: past it (and max_coast_s) any wheels relock
    bias_track_s: float = 0.5  # rule 5's lag term, the causal filter (Inputs; 0: off)
    smoother_bias_track_s: float = 0.0  # bias_track_s in Step 3's passes (0: off)
    #: not a setting of the spec: False leaves Step 2 rule 2's braking witness out (as the
    #: spec read before it), for a test of another rule on a log the witness would mend,
    #: or to show what the witness mends
    braking_witness: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 6's agreeing wheels out (as the
    #: spec read before c6fc0a6), to show what the rule mends
    agreeing_wheels: bool = True
    #: not a setting of the spec: False leaves the agreeing wheels' grade test out (their
    #: midrange within ``tol + grade_accel r`` of the gap's bridge, as the spec read before
    #: 4aaba06), to show what reading 30's grade test mends
    agreeing_grade_test: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 5a's braking on a sliding rail
    #: out (as the spec read before fc9f8c7), to show what the rule mends
    sliding_rail: bool = True
    #: not a setting of the spec: False lets any rolling axle's slide fire Step 3 rule 5a,
    #: an unbraked one's too (as the spec read before f9ca16c), to show what reading 33
    #: mends
    sliding_rail_braked_only: bool = True
    #: not a setting of the spec: False leaves Step 2 rule 2's free-rolling common mode out
    #: (as the spec read before 830df2e), to show what the rule mends
    free_common_mode: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 6's driven wheels under traction
    #: out, with an accelerometer and without (as the spec read before 9532108), to show
    #: what the rule mends
    traction_cap: bool = True
    #: not a setting of the spec: False bridges a start gap of a log that starts at rest by
    #: the extrapolation from the gap's end, as every start gap (as the spec read before
    #: 80fa05e), to show what reading 36 mends
    rest_start_gap: bool = True
    #: not a setting of the spec: False forces Step 2 rule 6's ``o_c`` to 0 in the coast
    #: width (not in rule 2b's relock bound, reading 38), the width without the tracker's
    #: offset (as the spec read before 19afc37), to show what reading 37 mends
    coast_offset: bool = True
    #: not a setting of the spec: False lifts Step 2 rule 2b's relock bound entirely once
    #: ``coast >= max_coast_s`` (as the spec read before 563de1f), to show what reading 38
    #: mends
    grade_relock: bool = True
    #: not a setting of the spec: False lets a relock in the grade bound's band take a group
    #: of fewer than half of the rolling axles (as the spec read before e76fb0e), to show
    #: what reading 39 mends
    half_group: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 6's floor at the braked wheels a
    #: sliding rail left out (as the spec read before ade12fe), to show what reading 41
    #: mends
    sliding_rail_floor: bool = True
    #: not a setting of the spec: False leaves Step 2 rule 6's braking coast's upper side
    #: open by its fastest wheel out (as the spec read before 59f11bb), to show what
    #: reading 42 mends
    braking_coast_open: bool = True
    #: not a setting of the spec: False reads Step 2 rule 2's "the train rolls" as some
    #: axle faster than rolling_speed and "stands still" as every axle below standing_speed
    #: (as the spec read before 54999fa), to show what reading 43 mends
    majorities: bool = True
    #: not a setting of the spec: False leaves Step 2 rule 2's "or when at least one axle
    #: rolls and the prediction too" out of "the train rolls", the majority alone (as the
    #: spec read before 14194d6), to show what reading 44 mends
    rolling_prediction: bool = True
    #: not a setting of the spec: False leaves the causal filter's waiver of Step 2 rule
    #: 2b's accelerometer requirement where rule 6's ``on_line`` holds out (as the spec
    #: read before 403b560), to show what reading 45 mends
    coast_line: bool = True
    #: not a setting of the spec: False runs Step 3's passes with the smoother's settings
    #: and without the causal filter's own rules on driven axles only too (as the spec read
    #: before 762b2b1), to show what reading 46 mends
    driven_passes_causal: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 6's both readings out (a gap
    #: whose wheels agree by the agreeing wheels' spread and reach tests where that rule
    #: does not run keeps its bounds as at any gap, as the spec read before d61f184), to
    #: show what reading 30's both readings mend
    both_readings: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 0b out (a free-rolling sensor
    #: that counts spurious pulses stays in the batch fusion, as the spec read before
    #: 072004e), to show what reading 47 mends
    faulty_sensors: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 5a's accelerometer test out (the
    #: train brakes by the used wheels' mean acceleration alone, as the spec read before
    #: 5814947), to show what reading 48 mends
    braking_by_accel: bool = True
    #: not a setting of the spec: False asks Step 3 rule 5a's accelerometer test of driven
    #: axles alone too (as the spec read from 5814947 to e368db6), to show what reading 49
    #: mends
    braking_accel_free_only: bool = True
    #: not a setting of the spec: False leaves streaming rule 0b out of the causal filter
    #: (``fuse(smooth=False)``: an axle its own jitter check warns of stays in the fusion,
    #: the warning only, as the spec read before f9cd80e), to show what reading 50 mends
    streaming_faulty: bool = True
    #: not a setting of the spec: False leaves Step 3 rule 7's reference against the driven
    #: axles out (the bounds do not widen by the driven wheels' reading, as the spec read
    #: before a5de452), to show what reading 51 mends
    reference_split: bool = True
    #: not a setting of the spec: False leaves streaming rule 7 out of the causal filter
    #: (``fuse(smooth=False)``: the lower bound does not widen by the driven wheels'
    #: reading, the judgements still recorded, as the spec read before 86c6a30), to show
    #: what reading 52 mends
    streaming_reference: bool = True
    #: not a setting of the spec: False leaves out, by streaming rule 0b, only an axle
    #: that over-reads by 0.01 (not one that reads 0.01 less), in state 1, and widens
    #: ``C_lo`` alone there (as the spec read before 2a7242d), to show what reading 54
    #: mends
    streaming_under_read: bool = True
    #: not a setting of the spec: False leaves streaming rule 0 out of the causal filter
    #: (``fuse(smooth=False)``: an axle that gives no pulse while most of the others run
    #: 10 m stays in Step 2 as any axle, the judgements and warnings still recorded, as the
    #: spec read before 68e7eb2), to show what reading 55 mends
    streaming_dead: bool = True
    #: not a setting of the spec: False makes every dead axle *out* of Step 2's parameters
    #: from the row after its judgement (the parameters those of the axles not dead, as
    #: at 68e7eb2), to show what 6bae57c amended (a dead axle that stopped while the
    #: train braked held in them until the train has stood and moves again)
    streaming_dead_held: bool = True
    #: not a setting of the spec: True takes a dead axle into rule 2b's ``G`` (a relock
    #: takes it back at that row) as reading 55 read 68e7eb2; f076da9 leaves it out
    streaming_dead_in_relock: bool = False
    #: not a setting of the spec: False leaves Step 3 rule 0c out of the smoother's passes
    #: (no dead spans: a silent counter is read as any axle, ``has_free`` the log's at every
    #: sample, as the spec read before b97d348), to show what reading 58 mends
    dead_spans: bool = True
    #: not a setting of the spec: False holds ``Ap = 0`` at rest and takes rule 2's (and
    #: rules 5 and 6's) at-rest median of an even count as the mean of the middle two (as
    #: the spec read before f32e200), to show what reading 59 (a) mends
    rest_accel: bool = True
    #: not a setting of the spec: False sets ``Ap = clamp(med_i g_i, -d_max, a_max)`` at
    #: rest at once (as the spec read before 70ee100, reading 59) in place of rule 1's
    #: following the median wheel's acceleration at the jerk limit, to show what reading
    #: 60 mends
    rest_accel_follow: bool = True
    #: not a setting of the spec: False keeps an axle off the median wheel's distance at
    #: rest a candidate (as the spec read before a35ab06), to show what reading 59 (b) mends
    rest_off_median: bool = True
    #: not a setting of the spec: False makes every dead span *out* (``has_free``) from its
    #: first sample, a wheel that stopped as the train braked too (as the spec read before
    #: a35ab06), to show what reading 59 (c) mends
    dead_span_braking: bool = True


@dataclass
class Output:
    """Everything a pass produces, per sample (N,) or per axle (n_axles, N)."""

    distance: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    state: np.ndarray  # (n_axles, N) int8
    used: np.ndarray  # (n_axles, N) bool
    axle_distance: np.ndarray  # (n_axles, N) compensated z_i
    axle_distance_raw: np.ndarray  # (n_axles, N) y_i - y_i(0)
    scales: np.ndarray  # (n_axles,)
    # only the causal filter fills these
    anomalous: np.ndarray | None = None
    candidate: np.ndarray | None = None
    bias: np.ndarray | None = None
    # (n_axles, N) bool: E_i(k), the axle left out (rules 8 and 9): the smoother's after
    # rule 5b, the causal filter's ``not candidate_i``
    left_out: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------------------
# Step 1: the per-axle observer (ALGORITHM.md section 3)
# ---------------------------------------------------------------------------------------


def model(T: float, sigma_u: float, q: float):
    """A, B, H, Q, R of ALGORITHM.md section 3 for period T and pulse distance q."""
    A = np.array(
        [
            [1.0, T, T**2 / 2, T**3 / 6],
            [0.0, 1.0, T, T**2 / 2],
            [0.0, 0.0, 1.0, T],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    B = np.array([[T**4 / 24], [T**3 / 6], [T**2 / 2], [T]])
    H = np.array([[1.0, 0.0, 0.0, 0.0]])
    Q = sigma_u**2 * (B @ B.T)
    R = np.array([[q**2 / 12]])
    return A, B, H, Q, R


@functools.lru_cache(maxsize=256)
def steady_state_gain(T: float, sigma_u: float, q: float) -> tuple[float, float, float, float]:
    """K = P H^T (H P H^T + R)^-1, P the a-priori covariance from the filter DARE."""
    A, _, H, Q, R = model(T, sigma_u, q)
    P = solve_discrete_are(A.T, H.T, Q, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return tuple(float(x) for x in K[:, 0])


def observe(y: np.ndarray, T: float, sigma_u: float, q: float, x0: list[float]):
    """Step 1 on one axle's distance y (m): returns d, v, a (each (N,))."""
    K = steady_state_gain(T, sigma_u, q)
    ys = np.asarray(y, dtype=np.float64).tolist()
    n = len(ys)
    d = [0.0] * n
    v = [0.0] * n
    a = [0.0] * n
    x = [float(c) for c in x0]  # [d, v, a, j]
    d[0], v[0], a[0] = x[0], x[1], x[2]
    for k in range(1, n):
        # predict x- = A x(k-1), A of ALGORITHM.md section 3 written out
        x_pred = [
            x[0] + T * x[1] + T**2 / 2 * x[2] + T**3 / 6 * x[3],
            x[1] + T * x[2] + T**2 / 2 * x[3],
            x[2] + T * x[3],
            x[3],
        ]
        # correct x(k) = x- + K (y(k) - x-[0])
        innovation = ys[k] - x_pred[0]
        x = [x_pred[j] + K[j] * innovation for j in range(4)]
        d[k], v[k], a[k] = x[0], x[1], x[2]
    return np.array(d), np.array(v), np.array(a)


def start_state(y: np.ndarray, T: float, q: float) -> list[float]:
    """Step 1's start rule: ``x(0) = [y(0) + e, v0, a0, 0]`` from the first second of y.

    The first ``M = max(5, round(1 s / T))`` samples (all if the log is shorter; fewer
    than 3: at rest), ``t_k = k T``, ``r_k = y(k) - y(0)`` and the least-squares parabola
    ``r ~ c0 + c1 t + c2 t^2``. Moving when ``r_{M-1} > 3 q`` and
    ``c1 > r_{M-1} / (2 t_{M-1})``: ``e = c0``, ``v0 = c1``, ``a0 = 2 c2``; else at rest.
    """
    ys = np.asarray(y, dtype=np.float64).tolist()
    M = min(len(ys), max(5, round(1.0 / T)))
    y0 = ys[0] if ys else 0.0
    if M < 3:
        return [y0, 0.0, 0.0, 0.0]
    t = [k * T for k in range(M)]
    r = [ys[k] - y0 for k in range(M)]
    # least squares through the design matrix [1, t, t^2] (not the normal equations)
    design = np.array([[1.0, tk, tk * tk] for tk in t])
    (c0, c1, c2), *_ = np.linalg.lstsq(design, np.array(r), rcond=None)
    moving = r[M - 1] > 3 * q and c1 > r[M - 1] / (2 * t[M - 1])
    if not moving:
        return [y0, 0.0, 0.0, 0.0]
    return [y0 + float(c0), float(c1), 2.0 * float(c2), 0.0]


# ---------------------------------------------------------------------------------------
# Step 2: the causal filter
# ---------------------------------------------------------------------------------------


def clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


def used_set(candidate: list[bool], powered: list[bool]) -> list[int]:
    """Rule 3: the unpowered candidates if there is one, else the powered candidates."""
    unpowered = [i for i, c in enumerate(candidate) if c and not powered[i]]
    if unpowered:
        return unpowered
    return [i for i, c in enumerate(candidate) if c and powered[i]]


def derived(p: Params, T: float, q: list[float], has_accel: bool, a_max: float, d_max: float):
    readmit_n = max(1, round(p.readmit_s / T))
    alpha_drift = min(1.0, T / p.drift_time_s)
    alpha_bias = min(1.0, T / p.bias_time_s)
    beta1 = min(1.0, 2 * T / p.track_time_s)
    q_max = max(q)
    a_unc = p.accel_uncertainty if has_accel else p.coast_accel_ratio * (a_max + d_max)
    return readmit_n, alpha_drift, alpha_bias, beta1, q_max, a_unc


def bias_track(p: Params) -> float:
    """Derived ``bias_track`` (reading 40): ``1 / bias_track_s``, 0 (no lag term) where the
    setting is 0; Step 3's passes run with ``bias_track_s = smoother_bias_track_s``."""
    return 1.0 / p.bias_track_s if p.bias_track_s > 0 else 0.0


def tolerance(p: Params, has_free: bool) -> float:
    """Step 2 rule 7's ``tol`` (reading 53): ``circumference_tolerance`` where the fusion
    has a free-rolling axle, else ``driven_circumference_tolerance``."""
    return p.circumference_tolerance if has_free else p.driven_circumference_tolerance


def coast_width(t: float, v: float, o: float, p: Params, a_unc: float) -> float:
    """Step 2's ``coast_width(t, v, o)``: ``o`` is rule 6's ``o_c`` (reading 37)."""
    return (p.speed_uncertainty + p.speed_gate_ratio * v + o) * t + a_unc * t**2 / 2


def mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def majorities(u: list[float], P_pred: float, p: Params) -> tuple[bool, bool]:
    """Step 2 rule 2's majorities over all axles of ``u`` (``v_i(k) / s_i``): whether the
    train rolls (``2 n_roll >= n``, ``u_i > rolling_speed``; or ``n_roll >= 1`` and rule
    1's ``P_pred > rolling_speed``, reading 44) and whether it stands still (``2 n_stand >
    n``, ``u_i < standing_speed``), all strict as written (reading 43).
    ``Params.majorities = False``: some axle rolls, every axle stands (before 54999fa);
    ``Params.rolling_prediction = False``: the majority alone (before 14194d6)."""
    if not p.majorities:
        return max(u) > p.rolling_speed, all(x < p.standing_speed for x in u)
    n_roll = sum(1 for x in u if x > p.rolling_speed)
    n_stand = sum(1 for x in u if x < p.standing_speed)
    rolls = 2 * n_roll >= len(u)
    if p.rolling_prediction:
        rolls = rolls or (n_roll >= 1 and P_pred > p.rolling_speed)
    return rolls, 2 * n_stand > len(u)


def causal_filter(
    d: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    y: np.ndarray,
    q: list[float],
    powered: list[bool],
    f: np.ndarray | None,
    a_max: float,
    d_max: float,
    T: float,
    p: Params,
    fixed_scales: np.ndarray | None = None,
    tau: float = 1.0,
    braked: list[bool] | None = None,
    alone: bool = False,
    leave_out: dict[int, int] | None = None,
    leave_out_state: dict[int, int] | None = None,
    dead_from: dict[int, tuple[frozenset[int], bool, bool]] | None = None,
    span_dead: np.ndarray | None = None,
    span_out: np.ndarray | None = None,
) -> Output:
    """Step 2 over observer outputs d, v, a (n_axles, N); y (n_axles, N) for rule 8 and
    streaming rule 0b's ``C_lo`` only.

    ``fixed_scales=None`` gives adaptive scales starting at 1. ``tau`` is the direction of
    time of the pass (rule 2, common mode): 1 forward, -1 for Step 3's backward pass.
    ``braked`` (per axle; ``None``: every axle braked) is read by rule 5's creep only.
    ``alone``: the causal filter used on its own (the streaming estimator and
    ``fuse(smooth=False)``), or one of Step 3's passes F1, F2, B where they are the causal
    filter's (Step 3's driven axles only, reading 46): only then does rule 2's common mode
    run with an accelerometer on driven axles only (reading 28), and rule 2b's waiver on
    the coast's line (reading 45) apply.
    ``leave_out`` (streaming rule 0b, reading 50; ``fuse(smooth=False)`` only): axle ->
    the row ``r + 1`` from which it is left out of the fusion, for good;
    ``leave_out_state`` (reading 54): axle -> its state from that row on, ``SLIP`` (the
    default) where its over-read was positive, ``SLIDE`` where negative.
    ``dead_from`` (streaming rule 0, reading 55; ``fuse(smooth=False)`` only, from
    :func:`streaming_dead`): row ``r + 1`` -> (the axles dead from that row on, whether
    Step 2 starts again after row ``r``, the dead axles *out* from that row on: Step 2's
    parameters those of the fusion's axles not out, docs/fusion.md 6bae57c), at the rows
    where that changes (a pair without the third: every dead axle out).
    ``span_dead`` (Step 3 rule 0c, reading 58; the smoother's passes only): per axle and
    sample of this pass (B's reversed), whether the axle is dead there (in one of its dead
    spans): read as streaming rule 0's dead axles (standing, never in rule 2b's ``R`` or
    ``G``), ``has_free`` at the sample the log's and some unpowered axle not dead there
    (rules 1, 2 and 5; rule 7's tolerance keeps the log's), and at the pass's first sample
    a dead axle starts as streaming rule 0's restart starts one.
    ``span_out`` (Step 3 rule 0c as amended a35ab06, reading 59; like ``span_dead``):
    whether the axle is *out* there; ``has_free`` at the sample is then the log's and some
    unpowered axle not out there (``None``: out where dead, reading 58).
    """
    n_axles, n = np.shape(d)
    leave_out = {} if leave_out is None else dict(leave_out)
    leave_out_state = {} if leave_out_state is None else dict(leave_out_state)
    dead_from = {} if dead_from is None else dict(dead_from)
    # Step 3 rule 0c (reading 58): the axles dead at each sample of this pass
    spans = None if span_dead is None else np.asarray(span_dead, dtype=bool).tolist()
    # ... and those out (reading 59: has_free reads these; out where dead unless given)
    outs = spans if span_out is None else np.asarray(span_out, dtype=bool).tolist()
    dead: set[int] = set()  # the axles streaming rule 0 holds dead at this row
    dead_out: set[int] = set()  # the dead axles Step 2's parameters leave out (6bae57c)
    restarts: list[int] = []  # the rows r after which Step 2 started again (reading 55)
    braked = [True] * n_axles if braked is None else [bool(x) for x in braked]
    has_accel = f is not None
    # plain Python floats from here on: slow on purpose, but not needlessly slow
    d, v, a, y = (np.asarray(x, dtype=np.float64).tolist() for x in (d, v, a, y))
    if has_accel:
        f = np.asarray(f, dtype=np.float64).tolist()
    readmit_n, alpha_drift, alpha_bias, beta1, q_max, a_unc = derived(
        p, T, q, has_accel, a_max, d_max
    )
    track_b = bias_track(p)  # rule 5's lag term (reading 40); 0: off
    has_free = not all(powered)
    driven = [i for i in range(n_axles) if powered[i]]  # the powered axles
    free = [i for i in range(n_axles) if not powered[i]]  # the unpowered axles
    adaptive = fixed_scales is None
    s = [1.0] * n_axles if adaptive else [float(x) for x in fixed_scales]
    every = range(n_axles)  # every axle of the file: the per-axle rows and lists
    axles = list(every)  # the axles in the fusion (streaming rule 0b leaves some out)
    out = []  # the axles streaming rule 0b left out, in the order it did
    scale_ties = 0

    def holds_unpowered(axle_set: list[int]) -> bool:
        return any(not powered[i] for i in axle_set)

    def is_reference(axle_set: list[int]) -> bool:
        return holds_unpowered(axle_set) or not free_k

    # one row per sample; turned into arrays at the end
    rows_D, rows_V, rows_A, rows_lo, rows_hi, rows_b = [], [], [], [], [], []
    rows_state, rows_anom, rows_cand, rows_used, rows_z = [], [], [], [], []
    rows_why = []  # why an axle is anomalous (WHY_*), for reading a disagreement
    rows_dead = []  # streaming rule 0's dead axles per row (reading 55)
    rows_dead_out = []  # streaming rule 0's out axles per row (6bae57c)
    rows_span_dead = []  # Step 3 rule 0c's dead axles per sample (reading 58)
    rows_span_out = []  # ... and its out axles per sample (reading 59)

    def not_dead() -> list[int]:
        """The fusion's axles not dead (reading 55): Step 2's parameters are theirs (all
        of the fusion's, should every one be dead, which the rule's majority never makes)."""
        return [i for i in axles if i not in dead] or list(axles)

    def parameter_axles() -> list[int]:
        """The axles Step 2's parameters (``has_free``, ``q_max``, rule 7's ``tol``) are
        over (streaming rule 0, reading 55): the fusion's axles not out (6bae57c; all of
        the fusion's, should every one be out)."""
        return [i for i in axles if i not in dead_out] or list(axles)

    # State at k = 0
    cand = [True] * n_axles
    # Step 3 rule 0c (reading 58): an axle dead at the pass's first sample (B's k = N-1)
    # starts as streaming rule 0's restart starts one: anomalous, no candidate, state 2,
    # agree 0; U, W and V from the others
    dead_0 = [i for i in every if spans is not None and spans[i][0]]
    for i in dead_0:
        cand[i] = False
    U = used_set(cand, powered)
    D = 0.0
    A = 0.0
    V = mean(v[i][0] / s[i] for i in U)
    P = V  # the tracker
    Ap = 0.0
    b = f[0] if has_accel else 0.0
    nb = 1  # the bias count: b is a running mean at first
    m = [0.0] * n_axles
    agree = [0 if i in dead_0 else readmit_n for i in every]
    free_k = has_free  # has_free at the sample (Step 3 rule 0c, reading 58)
    coast = 0.0
    h = 0  # the witness count (rule 2, braking witness)
    h_c = 0  # the common mode's count of every-axle-slower samples (reading 29)
    witnesses = 0  # how often it moved the prediction (extra["witnesses"])
    held = 0  # samples with h >= readmit_n whose firing conditions failed (extra["witness_held"])
    common_modes = 0  # how often rule 2's common mode fired (extra["common_modes"])
    driven_slower_fired = 0  # ... of them with an accelerometer on driven axles only
    free_common_modes = 0  # how often the free-rolling common mode fired (reading 32)
    v_c = 0.0
    o_c = 0.0  # the tracker's offset from the last trusted speed as a coast began
    a_c = 0.0  # the acceleration as a coast began (rule 6, reading 45)
    on_line = False  # every rolling wheel on the line v_c + a_c t so far (reading 45)
    # rule 2's rest (reading 56): never at k = 0; D_z = D(k-1) and z_i = d_i(k-1) where
    # the train came to rest at k (z_rest, not rule 8's z)
    rest = False
    D_z = 0.0
    z_rest = [0.0] * n_axles
    rests = 0  # how often the train came to rest (extra["rests"])
    line_waived = 0  # relocks the accelerometer's requirement refused and on_line let through

    def width(t: float) -> float:
        """coast_width(t, v_c, o_c): the bounds' (reading 37's switch forces its o_c to 0)."""
        return coast_width(t, v_c, o_c if p.coast_offset else 0.0, p, a_unc)

    C_lo = 0.0  # the bounds' permanent widening below D
    C_hi = 0.0  # ... and above it
    Asum = [0.0] * n_axles
    Bsum = [0.0] * n_axles
    z = [0.0] * n_axles
    base = p.bound_pulses * q_max + tolerance(p, has_free) * D
    rows_D.append(D)
    rows_V.append(V)
    rows_A.append(A)
    rows_lo.append(D - base)
    rows_hi.append(D + base)
    rows_b.append(b)
    rows_state.append([SLIDE if i in dead_0 else ADHERED for i in every])
    rows_anom.append([i in dead_0 for i in every])
    rows_cand.append(list(cand))
    rows_used.append([i in U for i in every])
    rows_z.append(list(z))
    rows_why.append([WHY_STANDING if i in dead_0 else 0 for i in every])
    rows_dead.append([False] * n_axles)
    rows_dead_out.append([False] * n_axles)
    rows_span_dead.append([i in dead_0 for i in every])
    rows_span_out.append([outs is not None and outs[i][0] for i in every])
    rows_e, rows_gate = [[0.0] * n_axles], [[0.0] * n_axles]  # rule 2's e_i and gate_i
    rows_on_line = [False]  # rule 6's on_line after the sample (false off a coast)
    rows_rest = [False]  # rule 2's at rest (reading 56), never at k = 0
    rows_turning = [[False] * n_axles]  # rule 2's turning_i (reading 56)

    # rule 2's at-rest median (reading 59, f32e200): the lower median over every axle of
    # the fusion (Params.rest_accel False: of an even count the mean of the middle two)
    med = lower_median if p.rest_accel else median

    def at_rest(k: int) -> tuple[float, float]:
        """Rule 5's at rest (readings 56, 57, 59): ``dD = D_z + med_i((d_i(k) - z_i) / s_i)
        - D(k-1)`` and ``V = max(0, med_i u_i)`` over every axle of the fusion, ``s_i`` the
        scales in force at this sample (before its update, which at rest is none), ``med``
        rule 2's (the lower median, reading 59)."""
        turned = med([(d[i][k] - z_rest[i]) / s[i] for i in axles])
        return D_z + turned - D, max(0.0, med([v[i][k] / s[i] for i in axles]))

    for k in range(1, n):
        # Streaming rule 0 (reading 55): the judgement after row k - 1 holds these axles
        # dead from row k on (taken as standing: never a candidate, f076da9: not even by
        # a relock), Step 2's parameters those of the fusion's axles not out (6bae57c);
        # where an axle that never counted was judged dead, Step 2 starts again after
        # row k - 1 as at k = 0 over the others, with the parameters in force from row k
        # on (after row k - 1's out set)
        if k in dead_from:
            dead, restart = set(dead_from[k][0]), dead_from[k][1]
            dead_out = set(dead_from[k][2]) if len(dead_from[k]) > 2 else set(dead)
            live = not_dead()
            params = parameter_axles()
            has_free = any(not powered[i] for i in params)
            q_max = max(q[i] for i in params)
            if restart:
                r = k - 1
                restarts.append(r)
                lo_r, hi_r = rows_lo[-1], rows_hi[-1]  # Step 2's, before streaming rule 7
                s = [1.0] * n_axles  # every scale 1 first: u_i = v_i(r)
                Asum = [0.0] * n_axles
                Bsum = [0.0] * n_axles
                for i in axles:
                    cand[i] = i not in dead
                    agree[i] = 0 if i in dead else readmit_n
                    m[i] = 0.0
                U = used_set(cand, powered)  # from the others
                D = median([y[i][r] for i in live])  # D = M
                A = 0.0
                V = mean(v[i][r] / s[i] for i in U)
                P = V
                Ap = 0.0
                b = f[r] if has_accel else 0.0
                nb = 1
                coast = 0.0
                h = 0
                h_c = 0
                on_line = False
                rest = False  # as at k = 0 (reading 56)
                # the bounds keep what they allowed: lo_0, hi_0 rule 7's around D = M
                # with C_lo = C_hi = 0 and the new parameters
                base_0 = p.bound_pulses * q_max + tolerance(p, has_free) * D
                C_lo = max(0.0, (D - base_0) - lo_r)
                C_hi = max(0.0, hi_r - (D + base_0))
        V_prev = V
        A_prev = A  # rule 6's A(k-1)
        P_prev = P  # the tracker after sample k-1 (rule 6's P(k-1))
        U_prev = U

        # Streaming rule 0b (reading 50): an axle the jitter check flagged at row k - 1 is
        # left out from row k on; Step 2 goes on over the others, with their parameters
        # alone, their scales learnt afresh, and the lower bound widened once by what the
        # fused distance had over the others' median count
        for j in sorted(i for i, row in leave_out.items() if row == k):
            axles = [i for i in axles if i != j]
            out.append(j)
            others = median([y[i][k - 1] for i in axles])
            C_lo = C_lo + max(0.0, D - others)
            # ... and the upper one by what the others' median count had over the fused
            # distance (reading 54: j may have under-read as well as over-read)
            if p.streaming_under_read:
                C_hi = C_hi + max(0.0, others - D)
            # over the fusion's axles not out (streaming rule 0, reading 55)
            has_free = any(not powered[i] for i in parameter_axles())
            driven = [i for i in axles if powered[i]]
            free = [i for i in axles if not powered[i]]
            q_max = max(q[i] for i in parameter_axles())
            for i in axles:
                s[i] = 1.0
                Asum[i] = Bsum[i] = 0.0
            s[j] = 1.0  # so rule 8 moves z_j with dD
            cand[j] = False
            U = U_prev = [i for i in U_prev if i != j]

        # Step 3 rule 0c (reading 58): in the smoother's passes an axle is dead at the
        # samples of its dead spans, read as streaming rule 0's dead ones; has_free at this
        # sample (rule 1's reference, rule 2's common modes and braking witness, rule 5's
        # tracker) is the log's and some unpowered axle not dead here (rule 7's tolerance
        # keeps the log's)
        span_k = {i for i in every if spans[i][k]} if spans is not None else set()
        dead_k = dead | span_k
        # ... has_free reads the axles *out* here (reading 59, a35ab06): a span that began
        # as the train braked is dead but not out until the train moves after a stop
        out_k = {i for i in every if outs[i][k]} if outs is not None else set()
        if out_k:
            free_k = has_free and any(not powered[i] and i not in out_k for i in axles)
        else:
            free_k = has_free

        # 1. Prediction
        if has_accel:
            # the accelerometer knows a grade: the vehicle's limits widened by grade_accel
            A_pred = clamp(f[k] - b, -d_max - p.grade_accel, a_max + p.grade_accel)
        else:
            if rest and p.rest_accel and p.rest_accel_follow:
                # at rest at k-1 (reading 60, 70ee100): the median wheel's acceleration
                # (rule 2's lower median over every axle of the fusion), followed at the
                # jerk limit in place of the used axles' mean
                target = med([a[i][k] / s[i] for i in axles])
            elif U_prev and is_reference(U_prev):
                target = mean(a[i][k] / s[i] for i in U_prev)
            else:
                target = Ap
            Ap = Ap + clamp(target - Ap, -p.jerk_limit * T, p.jerk_limit * T)
            A_pred = clamp(Ap, -d_max, a_max)
        P_pred = max(P + T * A_pred, 0.0)

        # 2. Per-axle test
        u = [v[i][k] / s[i] for i in every]
        g = [a[i][k] / s[i] for i in every]
        # the majorities (reading 43): the train rolls when at least half of its axles roll,
        # and stands still when more than half stand; one chattering sensor is one wheel
        # that rolls, not a train whose other wheels are locked or dead; and it rolls when
        # some axle rolls with rule 1's prediction (reading 44): wheels that lock under
        # braking while the train runs on are not a standing train
        rolls, stands_still = majorities([u[i] for i in axles], P_pred, p)
        # a wheel that stands while the train rolls is locked or its sensor dead (the
        # majority of this sample, reading 43); a dead axle (streaming rule 0, reading 55)
        # stands whatever the train does
        # stands whatever the train does (so does one dead by Step 3 rule 0c, reading 58)
        standing = [(u[i] < p.standing_speed and rolls) or i in dead_k for i in every]
        # stands: the train stands, at every sample whatever the rest (reading 57)
        stands = P_pred < p.low_speed and stands_still
        if stands:
            P_pred = 0.0
            Ap = 0.0
        # at rest (reading 57: three or more axles; false with one or two). At rest at
        # k-1, it stays at rest until half of its axles have turned more than
        # standstill_turn_m + q_i since it came to rest (then not at rest at k; it may come
        # to rest again from k + 1); not at rest at k-1, it comes to rest where it stands,
        # keeping D_z = D(k-1) and z_i = d_i(k-1)
        if len(axles) < 3:
            rest = False
        elif rest:
            n_turned = sum(
                1 for i in axles if abs(d[i][k] - z_rest[i]) > p.standstill_turn_m + q[i]
            )
            rest = not 2 * n_turned >= len(axles)
        elif stands:
            rest = True
            rests += 1
            D_z = D  # D(k-1) (a restart's M at its row r + 1)
            z_rest = [d[i][k - 1] for i in every]
        if rest:
            # the train moves as its median wheel (over every axle of the fusion): its
            # speed, the lower median (reading 59, f32e200); its acceleration is rule 1's
            # target from k + 1 on, followed (reading 60, 70ee100), no longer set here
            # (Params.rest_accel_follow False: set at once, as reading 59)
            if p.rest_accel and not p.rest_accel_follow:
                Ap = clamp(med([g[i] for i in axles]), -d_max, a_max)
            elif not p.rest_accel:
                Ap = 0.0
            P_pred = max(0.0, med([u[i] for i in axles]))
        e = [u[i] - P_pred for i in every]
        gate = [
            p.speed_gate
            + p.speed_gate_ratio * P_pred
            + q[i] / p.speed_gate_pulse_s
            + p.low_speed_gate * max(0.0, 1 - P_pred / p.low_speed)
            for i in every
        ]
        fast = [abs(e[i]) > gate[i] for i in every]
        moved = False  # whether the common mode moved the prediction on this sample
        # common mode: the whole train changed its motion. Without an accelerometer both
        # sides; with one and a free-rolling axle both sides; with one on driven axles
        # only, in the causal filter alone (not Step 3's passes), the slower side only
        # (reading 28: every driven wheel faster may be every one slipping)
        driven_slower = has_accel and not free_k
        if driven_slower:
            # every axle slower than the prediction on this sample, counted before the
            # test on every sample of such a pass (reading 29)
            h_c = h_c + 1 if all(e[i] < 0 for i in axles) else 0
        if len(axles) >= 2 and (free_k or not has_accel or (driven_slower and alone)):
            # at least one axle beyond its gate, and every axle on that same side; with an
            # accelerometer the slower side only while, in forward time, the prediction does
            # not brake and no wheel gains on it (a free-rolling wheel slides only braked,
            # a driven one too)
            all_above = any(e[i] > gate[i] for i in axles) and all(e[i] > 0 for i in axles)
            all_below = any(e[i] < -gate[i] for i in axles) and all(e[i] < 0 for i in axles)
            if has_accel:
                all_below = (
                    all_below
                    and tau * A_pred >= 0
                    and all(tau * g[i] <= tau * A_pred for i in axles)
                )
            if driven_slower:
                all_above = False  # only its every-axle-slower case
                # ... and only after readmit_n samples of every axle slower (reading 29)
                all_below = all_below and h_c >= readmit_n
            together = max(u[i] for i in axles) - min(u[i] for i in axles) <= min(
                gate[i] for i in axles
            )
            feasible = all(-d_max <= g[i] <= a_max for i in axles)
            if (all_above or all_below) and together and feasible:
                P_pred = mean(u[i] for i in axles)
                Ap = mean(g[i] for i in axles)
                if has_accel and free_k:
                    P_pred = mean(u[i] for i in axles if not powered[i])
                e = [u[i] - P_pred for i in every]  # the gates keep their values
                common_modes += 1
                moved = True
                if driven_slower:
                    driven_slower_fired += 1
        # free-rolling common mode (reading 32): with an accelerometer and >= 2 unpowered
        # axles, where the common mode above did not move the prediction, the every-axle-
        # slower case for the free-rolling wheels alone, whatever the driven ones do, and
        # only within two gates (a stopped sensor or bogie drops through them)
        if (
            p.free_common_mode
            and has_accel
            and len(free) >= 2
            and not moved
            and any(e[i] < -gate[i] for i in free)
            and all(e[i] < 0 and e[i] >= -2 * gate[i] for i in free)
            and tau * A_pred >= 0
            and all(tau * g[i] <= tau * A_pred for i in free)
            and max(u[i] for i in free) - min(u[i] for i in free) <= min(gate[i] for i in free)
            and all(-d_max <= g[i] <= a_max for i in free)
            # no unpowered axle stands while the train rolls (the majority, reading 43),
            # nor is dead (streaming rule 0 takes it as standing, reading 55)
            and not any(standing[i] for i in free)
        ):
            P_pred = mean(u[i] for i in free)
            Ap = mean(g[i] for i in free)
            e = [u[i] - P_pred for i in every]  # the gates keep their values
            free_common_modes += 1
        # braking witness (at least one powered axle; not without an accelerometer on
        # driven axles only): every driven wheel outrunning a free-rolling reference or a
        # coast by more than a gate while the prediction brakes, for readmit_n samples,
        # and then, at the firing sample only, the driven wheels together and none
        # spinning up: the reference slides, or the coast runs below the train (reading 27)
        witness_runs = has_accel or free_k
        if p.braking_witness and witness_runs and driven:
            if (
                (not U_prev or holds_unpowered(U_prev))
                and tau * A_pred < -p.braking_accel
                and all(e[i] > gate[i] for i in driven)
            ):
                h = h + 1
            else:
                h = 0
            if (
                h >= readmit_n
                and all(tau * g[i] <= 0 and -d_max <= g[i] <= a_max for i in driven)
                and max(u[i] for i in driven) - min(u[i] for i in driven)
                <= min(gate[i] for i in driven)
            ):
                h = 0
                P_pred = min(u[i] for i in driven)
                Ap = mean(g[i] for i in driven)
                e = [u[i] - P_pred for i in every]  # the gates keep their values
                for i in driven:
                    m[i] = 0.0
                    agree[i] = readmit_n - 1
                witnesses += 1
            elif h >= readmit_n:
                held += 1  # waited long enough, a firing condition failed: h is kept
        anom = [False] * n_axles
        state = [ADHERED] * n_axles
        why = [0] * n_axles
        turns = [False] * n_axles  # turning_i (reading 56)
        # at rest, rule 2's lower median of the distances since the train came to rest
        # (reading 59, a35ab06): an axle further than q_i + q_max from it is no candidate
        off_median = rest and p.rest_off_median
        if off_median:
            x = [(d[i][k] - z_rest[i]) / s[i] for i in every]
            x_med = med([x[i] for i in axles])
        for i in axles:
            fast[i] = abs(e[i]) > gate[i]
            # the cross error against the axles that may judge axle i
            J = [j for j in U_prev if j != i and (powered[i] or not powered[j])]
            if rest:
                c = 0.0  # at rest: no drift; turning_i is the test (reading 57)
            elif J:
                c = u[i] - mean(u[j] for j in J)
            elif i not in U_prev:
                c = e[i]
            else:
                c = 0.0
            if not fast[i]:  # a fast excursion's tail is not a drift
                m[i] = m[i] + alpha_drift * (clamp(c, -gate[i], gate[i]) - m[i])
            dgate = p.drift_gate + p.drift_gate_ratio * P_pred + q[i] / p.drift_time_s
            drifting = abs(m[i]) > dgate
            limit = g[i] > a_max + p.accel_margin or g[i] < -(d_max + p.accel_margin)
            # a wheel that turns on while the train rests: twice the distance at which half
            # of them end the rest (reading 56)
            turning = rest and abs(d[i][k] - z_rest[i]) > 2 * (p.standstill_turn_m + q[i])
            turns[i] = turning
            anom[i] = fast[i] or drifting or limit or standing[i] or turning
            reasons = (fast[i], drifting, limit, standing[i], turning)
            why[i] = next((c for c, hit in enumerate(reasons, start=1) if hit), 0)
            if anom[i]:
                agree[i] = 0
                if standing[i]:
                    w = -1.0
                elif turning:
                    w = 1.0
                elif fast[i]:
                    w = e[i]
                elif drifting:
                    w = m[i]
                else:
                    w = g[i]
                state[i] = SLIP if w > 0 else SLIDE
            else:
                agree[i] = min(agree[i] + 1, readmit_n)
                state[i] = ADHERED
            cand[i] = (not anom[i]) and agree[i] >= readmit_n
            # ... its state and agree_i as above: not flagged, it just does not move the
            # train (reading 59; before rule 2b's relock and rule 3's used set)
            if off_median and abs(x[i] - x_med) > q[i] + q_max:
                cand[i] = False

        # 2b. Relock: after a long coast, take back the axles that agree with each other
        if not U_prev and coast >= p.relock_s:
            # not standing: u_i >= standing_speed or the train does not roll (reading 43),
            # nor dead (reading 55)
            R = [i for i in axles if not standing[i]]
            V_r = None
            by_line = False  # the waiver let V_r through (reading 45)
            if R:
                smallest = min(abs(e[i]) for i in R)
                # the first within 1e-9 m/s of the smallest: a tie is not decided by rounding
                best = next(i for i in R if abs(e[i]) <= smallest + 1e-9)
                if all(e[i] > 0 for i in R):
                    V_r = min(u[i] for i in R)
                elif all(e[i] < 0 for i in R):
                    V_r = max(u[i] for i in R)
                else:
                    V_r = u[best]
                if has_accel:
                    # the wheels' gap to the prediction (reading 38): the accelerometer's
                    # own uncertainty until max_coast_s, then a grade the bias has not
                    # learnt from where the coast began, then (a runaway) none
                    if coast < p.max_coast_s:
                        allow = p.speed_gate + a_unc * coast
                    elif p.grade_relock and coast < max(p.max_coast_s, p.runaway_coast_s):
                        allow = p.speed_gate + o_c + p.grade_accel * coast
                    else:
                        allow = float("inf")
                    # in the causal filter alone the requirement is waived where every
                    # rolling wheel has kept to the coast's starting line (reading 45):
                    # wheels that carry on as the train did say the prediction is wrong
                    waived = alone and p.coast_line and on_line
                    if not abs(V_r - P_pred) <= allow:
                        if waived:
                            by_line = True
                        else:
                            V_r = None
            if V_r is not None:
                # every axle (of all) but a dead one: a relock does not take it back
                # (streaming rule 0, f076da9; at 68e7eb2 a dead one too, reading 55)
                G = [
                    i
                    for i in axles
                    if abs(u[i] - V_r) <= gate[i]
                    and not (i in dead_k and not p.streaming_dead_in_relock)
                ]
                # in the grade bound's band a relock needs half of R in G (reading 39):
                # wheels a grade leaves right agree with each other, sliding ones scatter
                in_band = has_accel and p.max_coast_s <= coast < max(
                    p.max_coast_s, p.runaway_coast_s
                )
                few = p.half_group and in_band and 2 * len(G) < len(R)
                if G and not few and all(-d_max <= g[i] <= a_max for i in G):
                    line_waived += by_line
                    P = P_pred = V_r
                    e = [u[i] - V_r for i in every]
                    for i in G:
                        anom[i] = False
                        why[i] = 0
                        state[i] = ADHERED
                        agree[i] = readmit_n
                        m[i] = 0.0
                        cand[i] = True

        # 3. Used set
        U = used_set(cand, powered)
        W = len(U)

        # 4. Leak allowance
        for i in U_prev:
            if anom[i]:
                C_lo = C_lo + p.leak_s * gate[i]
                C_hi = C_hi + p.leak_s * gate[i]

        if W > 0:
            # 5. Trusted step
            if coast > 0:
                C_lo = C_lo + width(coast)
                C_hi = C_hi + width(coast)
                coast = 0.0
            dD = sum((d[i][k] - d[i][k - 1]) / s[i] for i in U) / W
            V = max(sum(u[i] for i in U) / W, 0.0)
            A = sum(g[i] for i in U) / W
            if rest:
                # at rest, in place of the means (A stays the mean): the train moves as its
                # median wheel since it came to rest; the creep, the bias, the tracker and
                # the scales read these (reading 57)
                dD, V = at_rest(k)
            # creep, which the gates pass unseen: with driven axles only (no free-rolling
            # wheel to compare with) forward (over-reading) and, braking, back
            # (under-reading), by creep_ratio; with a free-rolling axle used, only back
            # while braking, by brake_creep_ratio times the braked share Wb / W of U (an
            # unbraked wheel has no brake to creep back under; a rounding of A = 0 is not
            # braking)
            if not holds_unpowered(U):
                C_lo = C_lo + p.creep_ratio * abs(dD)
                if A < -1e-9:
                    C_hi = C_hi + p.creep_ratio * abs(dD)
            elif A < -1e-9:
                Wb = sum(1 for i in U if braked[i])
                C_hi = C_hi + p.brake_creep_ratio * (Wb / W) * abs(dD)
            if has_accel:
                nb = nb + 1
                b = b + max(alpha_bias, 1 / nb) * (f[k] - A - b)
                # the lag term (rule 5, reading 40): the bias learns the tracker's lag,
                # only where no slip or slide explains the used axles off the prediction
                if track_b > 0 and (V - P_pred) * tau * A_pred <= 0:
                    b = b - alpha_bias * track_b * (V - P_pred)
            gain = beta1 if (holds_unpowered(U) or not free_k) else beta1 * p.standin_ratio
            if has_accel:
                gain = gain * p.accel_track_ratio  # the accelerometer predicts
            P = V if rest else P_pred + gain * (V - P_pred)  # at rest P = V (reading 57)
            learns = adaptive and not rest  # the scales learn nothing at rest
            moving = [i for i in axles if cand[i] and d[i][k] != d[i][k - 1]]
            if learns and abs(dD - SCALE_STEP_M) < SCALE_TIE_M and moving:
                scale_ties += 1  # "dD > 1e-9" is a floating-point coin toss that matters
            if learns and dD > SCALE_STEP_M:
                for i in axles:
                    if cand[i]:
                        Asum[i] += d[i][k] - d[i][k - 1]
                        Bsum[i] += dD
                        s[i] = clamp(
                            (p.scale_prior_m + Asum[i]) / (p.scale_prior_m + Bsum[i]),
                            1 - p.max_scale_deviation,
                            1 + p.max_scale_deviation,
                        )
        else:
            # 6. Coast step
            if coast == 0:
                # the speed and the tracker's offset from it when the coast began (reading 37)
                v_c = V_prev
                o_c = abs(P_prev - V_prev)
                # the acceleration then, and every wheel on its line so far (reading 45)
                a_c = A_prev
                on_line = True
            # a rolling axle (rule 2b's R: not standing) off the line v_c + a_c t beyond
            # its gate, t = coast + T (coast before its step below), ends on_line
            line = v_c + a_c * (coast + T)
            if any(abs(u[i] - line) > gate[i] for i in axles if not standing[i]):
                on_line = False
            A = A_pred
            V = P_pred
            # over the axles in the fusion (reading 50)
            e_min, e_max = min(e[i] for i in axles), max(e[i] for i in axles)
            u_min, u_max = min(u[i] for i in axles), max(u[i] for i in axles)
            if e_min > 0:
                V = min(V, u_min)
            if e_max < 0:
                V = max(V, u_max)
            # axles that agree with each other may be right and the prediction wrong:
            # the bounds keep their side open by what they say beyond this V (reading 5)
            open_hi = 0.0
            if u_max - u_min <= min(gate[i] for i in axles):
                if e_min > 0:
                    open_hi = T * (u_min - V)
                elif e_max < 0:
                    C_lo = C_lo + T * (V - u_max)
            # a braking coast below its fastest wheel may be too slow (no wheel turns
            # faster than the train under braking): the upper side open by that wheel,
            # agreeing or not, in place of the agreeing term where larger (reading 42)
            if p.braking_coast_open and A_pred < -1e-9 and u_max > V:
                open_hi = max(open_hi, T * (u_max - V))
            if open_hi > 0:
                C_hi = C_hi + open_hi
            dD = T * (V_prev + V) / 2
            if rest:
                dD, V = at_rest(k)  # rule 5's at rest; the widenings above kept the coast's V
            coast = coast + T
            P = V  # Ap unchanged

        # 7. Distance and bounds
        D_prev = rows_D[-1]  # rule 8's D(k-1): the row's output (a restart moves D)
        D = D + dD
        # has_free over the axles in the fusion: false from the row after streaming rule
        # 0b left the last free-rolling one out (reading 53)
        base = p.bound_pulses * q_max + tolerance(p, has_free) * D
        open_ = width(coast) if coast > 0 else 0.0

        # Streaming rule 8: E_i(k) = not candidate_i(k), s_i after this sample's update,
        # dD(k) = D(k) - D(k-1)
        for i in every:
            if not cand[i]:
                z[i] = z[i] + s[i] * (D - D_prev)
            else:
                z[i] = z[i] + y[i][k] - y[i][k - 1]

        # the axles streaming rule 0b left out: unused, no candidate (reading 50), slipping
        # where its over-read was positive, sliding where negative (reading 54)
        for j in out:
            state[j] = leave_out_state.get(j, SLIP)
            anom[j] = False
            why[j] = 0
        rows_D.append(D)
        rows_V.append(V)
        rows_A.append(A)
        rows_hi.append(D + base + C_hi + open_)
        rows_lo.append(D - base - C_lo - open_)
        rows_b.append(b)
        rows_state.append(state)
        rows_anom.append(list(anom))
        rows_cand.append(list(cand))
        rows_used.append([i in U for i in every])
        rows_z.append(list(z))
        rows_why.append(list(why))
        rows_dead.append([i in dead for i in every])
        rows_dead_out.append([i in dead_out for i in every])
        rows_span_dead.append([i in span_k for i in every])
        rows_span_out.append([i in out_k for i in every])
        rows_e.append(list(e))
        rows_gate.append(list(gate))
        rows_on_line.append(on_line if W == 0 else False)
        rows_rest.append(rest)
        rows_turning.append(turns)

    y_arr = np.array(y)
    return Output(
        distance=np.array(rows_D),
        speed=np.array(rows_V),
        accel=np.array(rows_A),
        lo=np.array(rows_lo),
        hi=np.array(rows_hi),
        state=np.array(rows_state, dtype=np.int8).T,
        used=np.array(rows_used, dtype=bool).T,
        axle_distance=np.array(rows_z).T,
        axle_distance_raw=y_arr - y_arr[:, :1],
        scales=np.array(s),
        anomalous=np.array(rows_anom, dtype=bool).T,
        candidate=np.array(rows_cand, dtype=bool).T,
        bias=np.array(rows_b),
        left_out=~np.array(rows_cand, dtype=bool).T,  # rule 9: E_i = not candidate_i
        extra={
            "scale_ties": scale_ties,
            "witnesses": witnesses,
            "witness_held": held,
            "common_modes": common_modes,
            "driven_slower": driven_slower_fired,
            "free_common_modes": free_common_modes,
            "why": np.array(rows_why, dtype=np.int8).T,
            "e": np.array(rows_e).T,
            "gate": np.array(rows_gate).T,
            "on_line": np.array(rows_on_line, dtype=bool),
            "at_rest": np.array(rows_rest, dtype=bool),
            "rests": rests,
            "turning": np.array(rows_turning, dtype=bool).T,
            "line_waived": line_waived,
            "dead_rows": np.array(rows_dead, dtype=bool).T,
            "dead_out": np.array(rows_dead_out, dtype=bool).T,
            "dead_restarts": restarts,
            "span_dead": np.array(rows_span_dead, dtype=bool).T,
            "span_out": np.array(rows_span_out, dtype=bool).T,
        },
    )


# ---------------------------------------------------------------------------------------
# Step 3: the batch smoother
# ---------------------------------------------------------------------------------------


def sliding_rail_brakes(
    U: list[int], powered: list[bool], mean_g: float, accel_mean: float, p: Params
) -> bool:
    """Step 3 rule 5a's "the train brakes" at a sample where some braked axle that rolls
    slides: the mean ``g_i`` over ``U`` (``mean_g``, the used set before 5a takes axles
    out) below ``-braking_accel`` and, where ``U`` holds an unpowered axle, the
    accelerometer's mean over the last ``readmit_s`` less F2's bias (``accel_mean``) too
    (reading 48); where every axle of ``U`` is powered, whatever the accelerometer says
    (reading 49)."""
    if not mean_g < -p.braking_accel:
        return False
    asks_accel = any(not powered[i] for i in U) or not p.braking_accel_free_only
    if p.braking_by_accel and asks_accel:
        return accel_mean < -p.braking_accel
    return True


def dead_spans(y: np.ndarray) -> list[tuple[int, int, int]]:
    """Step 3 rule 0c (docs/fusion.md b97d348; reading 58): the dead spans of the
    measured distances ``y`` (n_axles, N; the counter axles rules 0 and 0b left, at least
    two): for each axle ``i`` each maximal run ``[a, b]``, ``1 <= a <= b <= N-1``, of
    samples with ``y_i(k) = y_i(k-1)`` at every ``k`` of it over which more than half of
    the other axles ``j`` have ``|y_j(b) - y_j(a-1)| > DEAD_MOVE_M`` (strict). Returns
    ``(i, a, b)`` in axle order, then time."""
    y = np.asarray(y, dtype=np.float64)
    n_axles, n = y.shape
    spans: list[tuple[int, int, int]] = []
    if n_axles < 2:
        return spans
    yl = y.tolist()
    for i in range(n_axles):
        k = 1
        while k < n:
            if yl[i][k] != yl[i][k - 1]:
                k += 1
                continue
            a = k
            while k < n and yl[i][k] == yl[i][k - 1]:
                k += 1
            b = k - 1
            ran = sum(
                1 for j in range(n_axles) if j != i and abs(yl[j][b] - yl[j][a - 1]) > DEAD_MOVE_M
            )
            if 2 * ran > n_axles - 1:
                spans.append((i, a, b))
    return spans


def dead_span_outs(
    y: np.ndarray, spans: list[tuple[int, int, int]], T: float, braking_accel: float = 0.1
) -> list[int | None]:
    """Step 3 rule 0c as amended (docs/fusion.md a35ab06; reading 59): for each dead span
    ``(i, a, b)`` of ``spans`` the first sample from which it is *out* (``has_free`` reads
    the unpowered axles not out), ``None`` for never. ``a`` unless the train braked at
    ``r = a - 1`` (streaming rule 0's test, ``m = max(5, round(1 / T))``: ``r >= 4m``, over
    the other counter axles ``j`` with ``y_j(r) != y_j(r - m)``, none: it did not brake,
    :func:`median` of ``(y_j(r) - y_j(r - m)) - (y_j(r - 3m) - y_j(r - 4m))`` below ``-3
    braking_accel (m T)^2``, strict); then the first ``s`` of the span at which some other
    axle counts (``y_j(s) != y_j(s - 1)``) after a sample ``t`` of the span (``a <= t <
    s``, ``t >= m``) at which none had counted over the second before (``y_j(t) = y_j(t -
    m)`` for every other ``j``), ``None`` if there is none."""
    yl = np.asarray(y, dtype=np.float64).tolist()
    n_axles = len(yl)
    m = max(5, round(1 / T))
    outs: list[int | None] = []
    for i, a, b in spans:
        others = [j for j in range(n_axles) if j != i]
        r = a - 1
        counted = [j for j in others if r >= m and yl[j][r] != yl[j][r - m]]
        braked = bool(
            r >= 4 * m
            and counted
            and median(
                [(yl[j][r] - yl[j][r - m]) - (yl[j][r - 3 * m] - yl[j][r - 4 * m]) for j in counted]
            )
            < -3 * braking_accel * (m * T) ** 2
        )
        if not braked:
            outs.append(a)
            continue
        out = None
        stood = False  # a sample t of the span, t >= m, at which no other axle counted
        for k in range(a, b + 1):
            # s after such a t (t < s): some other axle counts at k
            if stood and any(yl[j][k] != yl[j][k - 1] for j in others):
                out = k
                break
            if k >= m and all(yl[j][k] == yl[j][k - m] for j in others):
                stood = True
        outs.append(out)
    return outs


def smoother(
    y: np.ndarray,
    q: list[float],
    powered: list[bool],
    f: np.ndarray | None,
    a_max: float,
    d_max: float,
    T: float,
    p: Params,
    braked: list[bool] | None = None,
) -> Output:
    """Step 3 on the per-axle distances y (n_axles, N), m; ``braked`` per axle (``None``:
    every axle braked), read by rule 5a and rule 7's creep."""
    n_axles, n = y.shape
    braked = [True] * n_axles if braked is None else [bool(x) for x in braked]
    has_accel = f is not None
    _, _, _, _, q_max, a_unc = derived(p, T, q, has_accel, a_max, d_max)

    # driven axles only (reading 46): with an accelerometer, no free-rolling axle and at
    # least three (live: rule 0's dead ones are not here) axles, the three passes are the
    # causal filter's in every respect, its parameters and its causal-only rules
    causal_passes = p.driven_passes_causal and has_accel and all(powered) and n_axles >= 3
    if not causal_passes:
        # the three passes track the axles with the smoother's share (Inputs)
        p = replace(
            p,
            accel_track_ratio=p.smoother_accel_track_ratio,
            max_coast_s=p.smoother_max_coast_s,
            bias_track_s=p.smoother_bias_track_s,
        )

    # Step 1, forward
    d = np.zeros((n_axles, n))
    v = np.zeros((n_axles, n))
    a = np.zeros((n_axles, n))
    starts = [start_state(y[i], T, q[i]) for i in range(n_axles)]
    for i in range(n_axles):
        d[i], v[i], a[i] = observe(y[i], T, p.jerk_rate_std, q[i], starts[i])
    # Step 1's start rule said at rest for every axle (e_i = v0_i = a0_i = 0; the
    # reference takes counters only), read by rule 6's start gap (reading 36)
    at_rest = all(x[0] == y[i][0] and x[1] == 0.0 and x[2] == 0.0 for i, x in enumerate(starts))

    # 0c. Dead spans (reading 58): each counter's silent run over which more than half of
    # the others ran 10 m; every pass reads an axle dead at the samples of its spans (B at
    # its sample k, so reversed)
    spans = dead_spans(y) if p.dead_spans else []
    span_rows = np.zeros((n_axles, n), dtype=bool)
    for i, a0, b0 in spans:
        span_rows[i, a0 : b0 + 1] = True
    span_dead = span_rows if spans else None
    span_dead_b = span_rows[:, ::-1].copy() if spans else None
    # ... out (has_free) from the sample dead_span_outs gives (reading 59, a35ab06; every
    # span out from its first sample with Params.dead_span_braking False)
    if p.dead_span_braking:
        span_outs = dead_span_outs(y, spans, T, p.braking_accel)
    else:
        span_outs = [a0 for _, a0, _ in spans]
    out_rows = np.zeros((n_axles, n), dtype=bool)
    for (i, _, b0), s0 in zip(spans, span_outs, strict=True):
        if s0 is not None:
            out_rows[i, s0 : b0 + 1] = True
    span_out = out_rows if spans else None
    span_out_b = out_rows[:, ::-1].copy() if spans else None

    # 1. F1 (adaptive scales), 2. F2 (fixed scales of F1)
    f1 = causal_filter(
        d,
        v,
        a,
        y,
        q,
        powered,
        f,
        a_max,
        d_max,
        T,
        p,
        braked=braked,
        alone=causal_passes,
        span_dead=span_dead,
        span_out=span_out,
    )
    s = f1.scales.tolist()
    f2 = causal_filter(
        d,
        v,
        a,
        y,
        q,
        powered,
        f,
        a_max,
        d_max,
        T,
        p,
        fixed_scales=s,
        braked=braked,
        alone=causal_passes,
        span_dead=span_dead,
        span_out=span_out,
    )

    # 3. B: the reversed log through Step 1 and the causal filter with the fixed scales
    yR = np.zeros((n_axles, n))
    for i in range(n_axles):
        for k in range(n):
            yR[i, k] = y[i, n - 1] - y[i, n - 1 - k]
    dR = np.zeros((n_axles, n))
    vR = np.zeros((n_axles, n))
    aR = np.zeros((n_axles, n))
    for i in range(n_axles):
        dR[i], vR[i], aR[i] = observe(yR[i], T, p.jerk_rate_std, q[i], start_state(yR[i], T, q[i]))
    fR = None if f is None else np.array([-f[n - 1 - k] for k in range(n)])
    bwd = causal_filter(
        dR,
        vR,
        aR,
        yR,
        q,
        powered,
        fR,
        d_max,
        a_max,
        T,
        p,
        fixed_scales=s,
        tau=-1.0,
        braked=braked,
        alone=causal_passes,
        span_dead=span_dead_b,
        span_out=span_out_b,
    )  # limits swapped: a_max^R = d_max, d_max^R = a_max; time runs backward (tau = -1)
    # its outputs at reversed index N-1-k belong to sample k
    candB = bwd.candidate[:, ::-1].tolist()
    anomB = bwd.anomalous[:, ::-1].tolist()
    stateB = bwd.state[:, ::-1].tolist()
    candF = f2.candidate.tolist()
    anomF = f2.anomalous.tolist()
    stateF = f2.state.tolist()

    # 4. the backward pass only extends what the forward pass found: a maximal run of
    # "not candidate" in B with no "not candidate" of F2 inside is cleared in B
    for i in range(n_axles):
        k = 0
        while k < n:
            if candB[i][k]:
                k += 1
                continue
            r0 = k
            while k < n and not candB[i][k]:
                k += 1
            if all(candF[i][j] for j in range(r0, k)):
                for j in range(r0, k):
                    candB[i][j] = True
                    anomB[i][j] = False

    # 4. Exclusion, states, used set
    E = [[False] * n for _ in range(n_axles)]
    state = [[ADHERED] * n for _ in range(n_axles)]
    Us: list[list[int]] = []
    for k in range(n):
        for i in range(n_axles):
            E[i][k] = not (candF[i][k] and candB[i][k])
            if anomF[i][k]:
                state[i][k] = stateF[i][k]
            elif anomB[i][k]:
                state[i][k] = stateB[i][k]
            else:
                state[i][k] = ADHERED
        Us.append(used_set([not E[i][k] for i in range(n_axles)], powered))

    # 5. Trusted samples (forward observer, fixed scales)
    dl, vl, al = d.tolist(), v.tolist(), a.tolist()
    V = [0.0] * n
    A = [0.0] * n
    dD = [0.0] * n

    # 5a. Braking on a sliding rail (with an accelerometer; before rule 5's means and rule
    # 5b's islands): where some braked axle that rolls (braked_i, u_i >= rolling_speed,
    # forward observer, fixed scales) has state 2 and the mean g_i over U(k) <
    # -braking_accel, and, where U(k) holds an unpowered axle, the accelerometer's mean over
    # the last readmit_s (less F2's bias) too (readings 48, 49), the braked axles of U(k) leave it; U keeps its unbraked ones, no new
    # rule 3 (reading 31); an unbraked axle's slide is its sensor's glitch (reading 33)
    sliding_rail = np.zeros(n, dtype=bool)  # the samples where the rule took axles out
    # the fastest u_i of the axles it took out there, rule 6's floor (reading 41); NaN: none
    rail_floor = np.full(n, np.nan)
    # the accelerometer's mean over the last readmit_s, (1/m) sum_{j=k-m+1..k} (f(j) - b(j)),
    # m = min(k + 1, readmit_n), b(j) F2's bias after sample j (reading 48); NaN: no
    # accelerometer
    rail_accel = np.full(n, np.nan)
    if has_accel:
        readmit_n = derived(p, T, q, has_accel, a_max, d_max)[0]
        for k in range(n):
            m = min(k + 1, readmit_n)
            total = 0.0
            for j in range(k - m + 1, k + 1):
                total += float(f[j]) - float(f2.bias[j])
            rail_accel[k] = total / m
    if has_accel and p.sliding_rail:
        for k in range(n):
            U = Us[k]
            if not U:
                continue
            slides = any(
                (braked[i] or not p.sliding_rail_braked_only)
                and state[i][k] == SLIDE
                and vl[i][k] / s[i] >= p.rolling_speed
                for i in range(n_axles)
            )
            if not slides:
                continue
            mean_g = sum(al[i][k] / s[i] for i in U) / len(U)
            if not sliding_rail_brakes(U, powered, mean_g, float(rail_accel[k]), p):
                continue
            out = [i for i in U if braked[i]]
            if not out:
                continue
            for i in out:
                E[i][k] = True
            rail_floor[k] = max(vl[i][k] / s[i] for i in out)
            Us[k] = [i for i in U if not braked[i]]
            sliding_rail[k] = True
    trusted = [len(U) > 0 for U in Us]

    # 5b. Islands (with an accelerometer, island_n > 0): a maximal trusted run shorter
    # than island_n samples with an empty U right before and right after it (not at the
    # log's start or end) joins the gaps: E_i = true for the axles of its U(k), then U(k)
    # is empty; the states are kept (reading 20)
    island_n = round(p.island_s / T)
    islands = []
    if has_accel and island_n > 0:
        k = 0
        while k < n:
            if not trusted[k]:
                k += 1
                continue
            r0 = k
            while k < n and trusted[k]:
                k += 1
            r1 = k - 1
            inside = r0 > 0 and r1 < n - 1  # so an empty U on both sides (the run is maximal)
            if inside and r1 - r0 + 1 < island_n:
                islands.append((r0, r1))
        for r0, r1 in islands:
            for k in range(r0, r1 + 1):
                for i in Us[k]:
                    E[i][k] = True
                Us[k] = []
                trusted[k] = False
    used = np.array([[i in U for U in Us] for i in range(n_axles)], dtype=bool)

    for k in range(n):
        U = Us[k]
        if not U:
            continue
        W = len(U)
        V[k] = max(sum(vl[i][k] / s[i] for i in U) / W, 0.0)
        A[k] = sum(al[i][k] / s[i] for i in U) / W
        if k > 0:
            dD[k] = sum((dl[i][k] - dl[i][k - 1]) / s[i] for i in U) / W

    # 6. Gaps: maximal runs of untrusted samples
    gaps = []
    k = 0
    while k < n:
        if trusted[k]:
            k += 1
            continue
        g0 = k
        while k < n and not trusted[k]:
            k += 1
        gaps.append((g0, k - 1))

    # the end speeds of an interior accelerometer bridge: medians over anchor_n trusted
    # samples beside the gap (reading 21)
    anchor_n = round(p.anchor_s / T)
    open_ = np.zeros(n)  # rule 7's open part inside a gap
    C_add = np.zeros(n)  # rule 7's C increments, at the sample from which they hold
    bridge = np.full(n, np.nan)  # rule 6's gap formula, before the clamps
    clamped = np.full(n, np.nan)  # after the wheel clamps, before the traction cap
    floored = np.zeros(n, dtype=bool)  # the gap samples whose V rule 5a's floor raised
    chord = np.full(n, np.nan)  # the braking gaps' straight line Va + (Vb - Va) tau / L
    braking_gaps: list[tuple[int, int]] = []
    band_lo = np.full(n, np.nan)  # the agreeing wheels' lo(k), on the gaps they bridge
    band_hi = np.full(n, np.nan)  # and their hi(k)
    apart = np.full(n, np.nan)  # their apart(k), the bridge's reading less theirs
    has_free = not all(powered)  # over the live axles (rule 0 took the dead ones out)
    agreeing_gaps: list[tuple[int, int]] = []
    # both readings (d61f184): the gaps whose bounds gained |apart| where the rule did not
    # run, and their apart(k) (NaN elsewhere)
    both_readings_gaps: list[tuple[int, int]] = []
    both_apart = np.full(n, np.nan)
    # driven wheels under traction (reading 34): the cap c(k) where the rule holds at a
    # sample (the bridge rises, c(k) >= rolling_speed), NaN elsewhere; the samples whose V
    # it lowered; the gaps it was tested on
    traction_cap = np.full(n, np.nan)
    traction_capped = np.zeros(n, dtype=bool)
    traction_gaps: list[tuple[int, int]] = []
    traction_m = max(1, round(TRACTION_HALF_S / T))
    driven = [i for i in range(n_axles) if powered[i]]
    q_min = min(q)
    rest_start_gaps: list[tuple[int, int]] = []
    for g0, g1 in gaps:
        start, end = g0 == 0, g1 == n - 1
        ka, kb = g0 - 1, g1 + 1
        # reading 36: a start gap of a log whose train stood there (every axle at rest by
        # Step 1's start rule) is an interior gap from a standstill at ka = -1
        rest = p.rest_start_gap and start and not end and at_rest
        if rest:
            rest_start_gaps.append((g0, g1))
        braking = False  # an interior gap without an accelerometer that brakes
        caps: dict[int, float] = {}  # reading 34: c(k) at the samples the rule caps
        if start and end:
            # no trusted sample at all: V = 0; no width (reading 9)
            for k in range(n):
                V[k] = 0.0
        elif start and not rest:
            Vb = V[kb]
            Ab = clamp(A[kb], -d_max, a_max)
            e_w = p.speed_uncertainty + p.speed_gate_ratio * Vb
            Ls = kb * T
            one_Ls = e_w * Ls + a_unc * Ls**2 / 2
            for k in range(g0, g1 + 1):
                V[k] = Vb - Ab * (kb - k) * T
                open_[k] = one_Ls
            C_add[kb] += one_Ls
        elif end:
            Va = V[ka]
            Aa = clamp(A[ka], -d_max, a_max)
            e_w = p.speed_uncertainty + p.speed_gate_ratio * Va
            for k in range(g0, g1 + 1):
                if has_accel:
                    A_c = clamp(f[k] - f2.bias[ka], -d_max - p.grade_accel, a_max + p.grade_accel)
                else:
                    A_c = Aa
                V[k] = max(V[k - 1] + T * A_c, 0.0)
                tau = (k - ka) * T
                open_[k] = e_w * tau + a_unc * tau**2 / 2
        else:
            L = (g1 - g0 + 2) * T  # at a rest start gap (kb + 1) T
            # rule 5's end speeds (a rest start gap: the standstill, Va = Aa = 0)
            Va5 = 0.0 if rest else V[ka]
            Va, Vb = Va5, V[kb]
            Aa = 0.0 if rest else clamp(A[ka], -d_max, a_max)
            Ab = clamp(A[kb], -d_max, a_max)
            if has_accel:
                b_a = f2.bias[max(ka, 0)]  # a rest start gap: F2's bias after sample 0
                if anchor_n > 1:
                    Va_m, Vb = anchor_speeds(V, f, b_a, trusted, ka, kb, anchor_n, T)
                    if not rest:  # no median at the standstill's end
                        Va = Va_m
                w = {ka: 0.0}
                for k in range(g0, kb + 1):
                    w[k] = w[k - 1] + T * (f[k] - b_a)
                for k in range(g0, g1 + 1):
                    tau = (k - ka) * T
                    V[k] = Va + w[k] + (Vb - Va - w[kb]) * tau / L
                if p.traction_cap and driven:
                    # reading 34: the accelerometer bridge's slope between h1 and h2
                    ends = (Vb - Va - w[kb]) / L  # its end correction, a slope
                    rise = {
                        k: (w[h2] - w[h1]) / ((h2 - h1) * T) + ends
                        for k, (h1, h2) in traction_windows(g0, g1, traction_m).items()
                    }
                    caps = traction_caps(y, s, q, driven, rise, g0, g1, T, traction_m, p)
                    traction_gaps.append((g0, g1))
            else:
                for k in range(g0, g1 + 1):
                    V[k] = hermite(Va, Aa, Vb, Ab, L, (k - ka) * T / L)
                # a braking gap (no accelerometer): Va - Vb > braking_accel * L, strict,
                # with rule 5's Va, Vb (reading 26)
                braking = Va - Vb > p.braking_accel * L
                if p.traction_cap and driven:
                    # reading 35: the Hermite's rise H(h2) - H(h1), before the clip at 0,
                    # with rule 5's Va, Aa, Vb, Ab (the bridge's own)
                    H = {h: hermite(Va, Aa, Vb, Ab, L, (h - ka) * T / L) for h in range(ka, kb + 1)}
                    rise = {
                        k: H[h2] - H[h1]
                        for k, (h1, h2) in traction_windows(g0, g1, traction_m).items()
                    }
                    caps = traction_caps(y, s, q, driven, rise, g0, g1, T, traction_m, p)
                    traction_gaps.append((g0, g1))
            if braking:
                braking_gaps.append((g0, g1))
            # rule 7's v_g takes rule 5's Va, Vb at ka, kb (not the anchors' medians)
            e_w = p.speed_uncertainty + p.speed_gate_ratio * max(Va5, V[kb])
            for k in range(g0, g1 + 1):
                tau = (k - ka) * T
                if tau <= L / 2:
                    open_[k] = e_w * tau + a_unc * (tau**2 / 2)
                else:
                    open_[k] = e_w * tau + a_unc * (L**2 / 4 - (L - tau) ** 2 / 2)
            C_add[kb] += e_w * L + a_unc * L**2 / 4
        # agreeing wheels (reading 30): with an accelerometer, a free-rolling axle and >= 2
        # axles, a gap (not a log with no trusted sample) whose wheels all agree within tol
        # at every sample, their midrange reachable from rule 5's V(ka) and V(kb) and
        # within what an unlearnt grade explains of the clipped formula (4aaba06), is
        # bridged by the formula above (clipped at 0) kept inside the wheels' band
        # [lo, hi]; the bounds widen by |apart|, the formula's clipped reading less the
        # band-kept one integrated over the gap
        wheels = (
            agreeing_band(vl, s, q_min, V, g0, g1, n, T, a_max, d_max, p, rest=rest)
            if (p.agreeing_wheels and has_accel and has_free and n_axles >= 2)
            and not (start and end)
            else None
        )
        # both readings (d61f184, reading 30): where the rule does not run (driven axles
        # only, or its grade test refuses) but the wheels agree by its spread and reach
        # tests, V stays the gap's own (and every rule below), and the bounds gain |apart|
        # with the speed the rule would have taken, min(max(b, lo), hi)
        both = (
            agreeing_band(vl, s, q_min, V, g0, g1, n, T, a_max, d_max, p, rest=rest, grade=False)
            if wheels is None
            and (p.agreeing_wheels and p.both_readings and has_accel and n_axles >= 2)
            and not (start and end)
            else None
        )
        # (at most one of the two: both readings only where the rule does not run)
        for band, gaps_of, apart_of in (
            (both, both_readings_gaps, both_apart),
            (wheels, agreeing_gaps, apart),
        ):
            if band is None:
                continue
            gaps_of.append((g0, g1))
            kept, run = _kept_in_band(band, V, g0, T)
            for k in range(g0, g1 + 1):
                apart_of[k] = run[k - g0]
                open_[k] += abs(run[k - g0])
            if not end:
                C_add[kb] += abs(run[-1])
            if band is wheels:  # the rule's V: the formula kept inside the wheels' band
                for k in range(g0, g1 + 1):
                    V[k] = kept[k - g0]
                    band_lo[k], band_hi[k] = wheels[k - g0]
        # the common tail of rule 6, sample by sample (end gaps already clipped above):
        # the wheel clamp where every axle slips or every axle slides (at a braking gap
        # only the slides one, then the lift to the fastest wheel capped by the chord; at
        # a gap the agreeing wheels bridge, neither), then the rate clamp from the sample
        # before, then V >= 0
        for k in range(g0, g1 + 1):
            bridge[k] = V[k]
            if wheels is not None:
                pass
            elif all(state[i][k] == SLIP for i in range(n_axles)) and not braking:
                V[k] = min(V[k], min(vl[i][k] / s[i] for i in range(n_axles)))
            elif all(state[i][k] == SLIDE for i in range(n_axles)):
                V[k] = max(V[k], max(vl[i][k] / s[i] for i in range(n_axles)))
            if braking:
                # no wheel turns faster than a braking train: the fastest wheel lifts the
                # bridge, never above the straight line between the gap's ends
                tau = (k - ka) * T
                chord[k] = Va + (Vb - Va) * tau / L
                fastest = max(vl[i][k] / s[i] for i in range(n_axles))
                V[k] = max(V[k], min(fastest, chord[k]))
            if p.sliding_rail_floor and not np.isnan(rail_floor[k]):
                # braked wheels a sliding rail left out (rule 6, reading 41): where rule 5a
                # took axles out, no braked wheel turns faster than a braking train, so the
                # bridge is not below the fastest of them; after the rules above (agreeing
                # wheels or not), before the traction cap and the rate clamp
                floored[k] = rail_floor[k] > V[k]
                V[k] = max(V[k], rail_floor[k])
            clamped[k] = V[k]
            if k in caps:
                # driven wheels under traction (readings 34, 35): where the bridge (the
                # accelerometer's or the Hermite) rises, no faster than the fastest driven
                # wheel's counted mean speed over the window plus one pulse; after the
                # every-axle rules (at an agreeing wheels' gap too, at a braking gap after
                # the lift to the fastest wheel), before the rate clamp
                traction_cap[k] = caps[k]
                traction_capped[k] = caps[k] < V[k]
                V[k] = min(V[k], caps[k])
            if k >= 1:
                # the speed moves by no more than the vehicle's limits (+ accel_margin)
                # per sample from V(k-1) as final (this loop's in the gap), at the gap's
                # first sample from the bridge's start speed Va (the anchored one)
                before = Va if k == g0 else V[k - 1]
                V[k] = clamp(
                    V[k],
                    before - (d_max + p.accel_margin) * T,
                    before + (a_max + p.accel_margin) * T,
                )
            V[k] = max(V[k], 0.0)
            if k == 0:
                dD[k] = 0.0
                A[k] = 0.0
            else:
                dD[k] = T * (V[k - 1] + V[k]) / 2
                A[k] = (V[k] - V[k - 1]) / T

    D = np.zeros(n)
    for k in range(1, n):
        D[k] = D[k - 1] + dD[k]

    # 7. Bounds
    lo = np.zeros(n)
    hi = np.zeros(n)
    C_lo = 0.0
    C_hi = 0.0
    for k in range(n):
        C_lo = C_lo + C_add[k]
        C_hi = C_hi + C_add[k]
        # creep at a trusted sample k >= 1 (U(k) not empty after rule 5b): driven axles
        # only (U(k) holds no unpowered axle): C_lo, and C_hi while braking, by
        # creep_ratio; an unpowered axle in U(k): C_hi while braking, by
        # brake_creep_ratio * Wb(k) / W(k), the braked share of U(k); A is still rule
        # 5's value at a trusted sample
        if k >= 1 and Us[k]:
            if not any(not powered[i] for i in Us[k]):
                C_lo = C_lo + p.creep_ratio * abs(dD[k])
                if A[k] < -1e-9:
                    C_hi = C_hi + p.creep_ratio * abs(dD[k])
            elif A[k] < -1e-9:
                Wk = len(Us[k])
                Wb = sum(1 for i in Us[k] if braked[i])
                C_hi = C_hi + p.brake_creep_ratio * (Wb / Wk) * abs(dD[k])
        # has_free over the axles the smoother runs on, rules 0 and 0b's left out (reading 53)
        base = p.bound_pulses * q_max + tolerance(p, has_free) * D[k]
        hi[k] = D[k] + base + C_hi + open_[k]
        lo[k] = D[k] - base - C_lo - open_[k]

    # 7, the reference against the driven axles (reading 51): with free-rolling and
    # driven axles among those the smoother runs on that count at all, s_d the median of
    # the driven ones' factors over the free-rolling axles' 50 m spans; the lower bound
    # only, at every sample, after the rest of the rule
    s_d, factors, ref_spans = driven_factor(y, powered)
    split_lo = 0.0
    if p.reference_split and not np.isnan(s_d):
        split_lo = reference_split(s_d)
    if split_lo:
        for k in range(n):
            lo[k] = lo[k] - split_lo * abs(D[k])
    split_warnings = [("lo", split_lo)] if split_lo else []

    # 8. Per-axle compensated distance
    yl = y.tolist()
    z = [[0.0] * n for _ in range(n_axles)]
    for i in range(n_axles):
        for k in range(1, n):
            if E[i][k]:
                z[i][k] = z[i][k - 1] + s[i] * dD[k]
            else:
                z[i][k] = z[i][k - 1] + yl[i][k] - yl[i][k - 1]

    # 9. Intervals: the runs of state != 0 (the passes' states of rule 4) with only
    # samples of E (after rule 5b) between them joined, each from its first anomalous
    # sample to its last; every sample of one takes its kind (the state column agrees
    # with the events), the left-out samples outside them keep state 0
    raw = y - y[:, :1]
    pass_state = np.array(state, dtype=np.int8)
    for i in range(n_axles):
        for k0, k1, kind, _ in intervals(pass_state[i], np.array(E[i]), np.array(z[i]), raw[i]):
            for k in range(k0, k1 + 1):
                state[i][k] = SLIP if kind == "slip" else SLIDE

    return Output(
        distance=D,
        speed=np.array(V),
        accel=np.array(A),
        lo=lo,
        hi=hi,
        state=np.array(state, dtype=np.int8),
        used=used,
        axle_distance=np.array(z),
        axle_distance_raw=y - y[:, :1],
        scales=np.array(s),
        left_out=np.array(E),
        extra={
            "pass_state": pass_state,
            "excluded": np.array(E),
            "f1": f1,
            "f2": f2,
            "backward": bwd,
            "gaps": gaps,
            "braking_gaps": braking_gaps,
            "agreeing_gaps": agreeing_gaps,
            "both_readings_gaps": both_readings_gaps,
            "both_apart": both_apart,
            "traction_gaps": traction_gaps,
            "rest_start_gaps": rest_start_gaps,
            "traction_cap": traction_cap,
            "traction_capped": traction_capped,
            "band_lo": band_lo,
            "band_hi": band_hi,
            "apart": apart,
            "bridge": bridge,
            "wheel_clamped": clamped,
            "chord": chord,
            "islands": islands,
            "sliding_rail": sliding_rail,
            "rail_floor": rail_floor,
            "rail_accel": rail_accel,
            "rail_floored": floored,
            "scale_ties": f1.extra["scale_ties"],
            "driven_scale": s_d,
            "driven_factors": factors,
            "reference_spans": ref_spans,
            "split_lo": split_lo,
            "split_warnings": split_warnings,
            "dead_spans": spans,
            "dead_span_rows": span_rows,
            "dead_span_outs": span_outs,  # reading 59: each span's first out sample
            "dead_span_out_rows": out_rows,
        },
    )


def reference_spans(r: np.ndarray | list[float]) -> list[tuple[int, int]]:
    """Step 3 rule 7's spans (reading 51), as the factor check cuts them: the edges are
    sample 0 and, for each multiple of ``SPAN_M``, the first sample where the running
    maximum of ``r`` (the free-rolling axles' mean counted distance, m) reaches it; the
    spans run from edge to edge (none after the last edge: the rest of the log reaches no
    mark), those over which ``r`` counts more than ``SPAN_MIN_M`` kept, as ``(k0, k1)``
    pairs."""
    r = [float(x) for x in r]
    edges = [0]
    top = -math.inf
    mark = 1
    for k, x in enumerate(r):
        top = max(top, x)
        while top >= mark * SPAN_M:
            edges.append(k)
            mark += 1
    return [(k0, k1) for k0, k1 in itertools.pairwise(edges) if r[k1] - r[k0] > SPAN_MIN_M]


def driven_factor(
    y: np.ndarray, powered: list[bool], count: int = SPAN_COUNT
) -> tuple[float, list[float], list[tuple[int, int]]]:
    """Step 3 rule 7's ``s_d`` (reading 51) on the per-axle distances ``y`` (n_axles, N;
    the smoother's axles, rule 0 and 0b's left out): over the axles that count at all,
    where there are free-rolling and driven ones, ``r`` the free-rolling ones' mean
    counted distance, the spans :func:`reference_spans` keeps (at least ``SPAN_COUNT``),
    each driven axle's factor the median over the spans it counted in (count > 0) of its
    count over ``r``'s, ``s_d`` the median of those factors. Returns ``s_d`` (NaN where the
    rule does not apply), the factor per axle (NaN where it has none: counted in fewer
    than ``count`` kept spans) and the spans. ``count`` (``SPAN_COUNT`` by default) only
    for a hand test on fewer spans."""
    y = np.asarray(y, dtype=np.float64)
    n_axles = y.shape[0]
    factors = [math.nan] * n_axles
    raw = [[float(x - row[0]) for x in row] for row in y]
    counts = [any(x != 0.0 for x in raw[i]) for i in range(n_axles)]
    free = [i for i in range(n_axles) if counts[i] and not powered[i]]
    driven = [i for i in range(n_axles) if counts[i] and powered[i]]
    if not free or not driven:
        return math.nan, factors, []
    n = y.shape[1]
    r = [sum(raw[i][k] for i in free) / len(free) for k in range(n)]
    spans = reference_spans(r)
    if len(spans) < count:
        return math.nan, factors, spans
    for i in driven:
        ratios = [
            (raw[i][k1] - raw[i][k0]) / (r[k1] - r[k0])
            for k0, k1 in spans
            if raw[i][k1] - raw[i][k0] > 0
        ]
        if len(ratios) >= count:
            factors[i] = median(ratios)
    have = [x for x in factors if not math.isnan(x)]
    return (median(have) if have else math.nan), factors, spans


def reference_split(s_d: float, split: float | None = None) -> float:
    """Step 3 rule 7, the reference against the driven axles (reading 51): the factor of
    ``|D|`` by which the lower bound widens, ``1 - s_d`` if ``1 - s_d >= REFERENCE_SPLIT``
    (in floating point as written, inclusive), else 0.0; the upper bound never widens.
    ``split`` (the spec's constant by default) only for a test of the threshold with
    numbers floating point holds exactly."""
    split = REFERENCE_SPLIT if split is None else split
    return 1 - s_d if 1 - s_d >= split else 0.0


def _kept_in_band(
    band: list[tuple[float, float]], V: list[float], g0: int, T: float
) -> tuple[list[float], list[float]]:
    """Step 3 rule 6 (reading 30): over a gap from ``g0`` whose wheels' band is ``band``
    (``lo(k), hi(k)`` per sample), the gap's formula clipped at 0, ``b(k) = max(0, V(k))``,
    kept inside the band, ``min(max(b, lo), hi)``, and ``apart(k)``, the running sum of
    ``T (b - kept)``."""
    kept: list[float] = []
    run: list[float] = []
    apart_k = 0.0
    for k, (lo, hi) in enumerate(band, start=g0):
        b = max(0.0, V[k])  # the gap's formula above, clipped at 0
        v_w = min(max(b, lo), hi)
        apart_k += T * (b - v_w)
        kept.append(v_w)
        run.append(apart_k)
    return kept, run


def agreeing_band(
    vl: list[list[float]],
    s: list[float],
    q_min: float,
    V: list[float],
    g0: int,
    g1: int,
    n: int,
    T: float,
    a_max: float,
    d_max: float,
    p: Params,
    rest: bool = False,
    grade: bool = True,
) -> list[tuple[float, float]] | None:
    """Step 3 rule 6, agreeing wheels: the band ``(lo(k), hi(k))`` of the slowest and the
    fastest wheel at every sample of the gap ``[g0, g1]``, or None if at one of them the
    wheels do not agree (``hi - lo > tol``), their midrange ``c = (lo + hi) / 2`` is not
    reachable from the gap's ends (rule 5's ``V(ka)`` where ``g0 > 0``, ``V(kb)`` where
    ``g1 < N - 1``) or (4aaba06, the grade test) ``|c - b| > tol + grade_accel * r``, all
    non-strict as written. ``u_i = v_i / s_i`` (forward observer, fixed scales) over every
    axle, used or not. ``V`` holds the gap's formula on ``[g0, g1]`` (an end gap's chain
    already clipped), so ``b(k) = max(0, V(k))``; ``r(k) = tau (L - tau) / L`` at an
    interior gap and at a start gap from a standstill (``rest``: ``ka = -1``, ``L = (kb + 1)
    T``), ``tau`` at an end gap, ``(kb - k) T`` at any other start gap (reading 30).
    ``grade`` False leaves the grade test out (the spread and reach tests alone, which the
    both-readings clause of d61f184 reads)."""
    ka, kb = g0 - 1, g1 + 1
    slower = d_max + p.accel_margin  # the most the train loses a second (forward time)
    faster = a_max + p.accel_margin  # the most it gains
    start, end = g0 == 0, g1 == n - 1
    L = (g1 - g0 + 2) * T  # an interior gap's; a rest start gap's (kb + 1) T
    out: list[tuple[float, float]] = []
    for k in range(g0, g1 + 1):
        u = [vl[i][k] / s[i] for i in range(len(vl))]
        lo, hi = min(u), max(u)
        tol = p.speed_gate + p.speed_gate_ratio * lo + q_min / p.speed_gate_pulse_s
        if hi - lo > tol:
            return None
        c = (lo + hi) / 2
        if g0 > 0:
            tau = (k - ka) * T
            if not (V[ka] - tol - slower * tau <= c <= V[ka] + tol + faster * tau):
                return None
        if g1 < n - 1:
            back = (kb - k) * T
            if not (V[kb] - tol - faster * back <= c <= V[kb] + tol + slower * back):
                return None
        if grade and p.agreeing_grade_test:
            # the grade test (4aaba06): the bridge's one bias correction leaves a grade
            # moving within grade_accel at most grade_accel r(k) off the train
            tau = (k - ka) * T
            if end:
                r = tau
            elif start and not rest:
                r = (kb - k) * T
            else:
                r = tau * (L - tau) / L
            b = max(0.0, V[k])  # the gap's formula, clipped at 0
            if not abs(c - b) <= tol + p.grade_accel * r:
                return None
        out.append((lo, hi))
    return out


def hermite(Va: float, Aa: float, Vb: float, Ab: float, L: float, x: float) -> float:
    """Step 3 rule 6's cubic Hermite bridge of an interior gap without an accelerometer,
    before the clip at 0: ``h00(x) Va + h10(x) L Aa + h01(x) Vb + h11(x) L Ab``."""
    h00 = 2 * x**3 - 3 * x**2 + 1
    h10 = x**3 - 2 * x**2 + x
    h01 = -2 * x**3 + 3 * x**2
    h11 = x**3 - x**2
    return h00 * Va + h10 * L * Aa + h01 * Vb + h11 * L * Ab


def traction_windows(g0: int, g1: int, m: int) -> dict[int, tuple[int, int]]:
    """Step 3 rule 6, driven wheels under traction: the rise test's window ``(h1, h2)`` at
    each sample ``k`` of the interior gap ``[g0, g1]``, ``h1 = max(k - m, g0)``, ``h2 =
    min(k + m, kb)``."""
    kb = g1 + 1
    return {k: (max(k - m, g0), min(k + m, kb)) for k in range(g0, g1 + 1)}


def traction_caps(
    y: np.ndarray,
    s: list[float],
    q: list[float],
    driven: list[int],
    rise: dict[int, float],
    g0: int,
    g1: int,
    T: float,
    m: int,
    p: Params,
) -> dict[int, float]:
    """Step 3 rule 6, driven wheels under traction (readings 34, 35), at an interior gap
    ``[g0, g1]``: ``{k: c(k)}`` at each sample where the bridge rises, ``rise[k] > 0``
    over :func:`traction_windows`' ``h1 = max(k - m, g0)``, ``h2 = min(k + m, kb)`` (with
    an accelerometer ``(w(h2) - w(h1)) / ((h2 - h1) T) + (Vb - Va - w(kb)) / L``, ``w`` the
    bridge's, ``Va, Vb`` its anchored end speeds; without one ``H(h2) - H(h1)``, ``H`` the
    cubic Hermite before the clip at 0), and ``c(k) >= rolling_speed``; ``c(k) = max_i (y_i(k2) - y_i(k1)) / ((k2 -
    k1) T s_i) + q_d / ((k2 - k1) T)`` over the powered axles ``driven``, ``k1 = max(k - m,
    ka)``, ``k2 = h2``, ``q_d`` their largest pulse distance."""
    ka = g0 - 1
    q_d = max(q[i] for i in driven)
    caps: dict[int, float] = {}
    for k, (_, h2) in traction_windows(g0, g1, m).items():
        if not rise[k] > 1e-9:  # m/s^2 (accelerometer) or m/s (Hermite), not a rounding
            continue
        k1, k2 = max(k - m, ka, 0), h2  # from max(k - m, 0) at a rest start gap (ka = -1)
        span = (k2 - k1) * T
        fastest = max((float(y[i, k2]) - float(y[i, k1])) / (span * s[i]) for i in driven)
        c = fastest + q_d / span
        if c >= p.rolling_speed:
            caps[k] = c
    return caps


def lower_median(values: list[float]) -> float:
    """Step 2 rule 2's at-rest ``med`` (f32e200, reading 59): the ``ceil(n/2)``-th smallest
    value (the median of an odd count, the lower of the middle two of an even one)."""
    ordered = sorted(values)
    return ordered[(len(ordered) + 1) // 2 - 1]


def median(values: list[float]) -> float:
    """The middle value; of an even count the mean of the middle two."""
    ordered = sorted(values)
    m = len(ordered)
    if m % 2:
        return ordered[m // 2]
    return (ordered[m // 2 - 1] + ordered[m // 2]) / 2


def anchor_speeds(
    V: list[float],
    f: list[float] | np.ndarray,
    b_a: float,
    trusted: list[bool],
    ka: int,
    kb: int,
    anchor_n: int,
    T: float,
) -> tuple[float, float]:
    """Step 3 rule 6, an interior gap with an accelerometer: ``Va, Vb`` as medians over the
    trusted samples next to the gap, each carried to the gap's end by the accelerometer.

    ``Va = median(V(j) + sum_{i=j+1..ka} T (f(i) - b_a))`` over ``j = ka, ka-1, ..`` while
    ``j >= 0``, ``ka - j < anchor_n`` and ``j`` is trusted (stopping at the first that is
    not); ``Vb = median(V(j) - sum_{i=kb+1..j} T (f(i) - b_a))`` over ``j = kb, kb+1, ..``
    while ``j <= N-1``, ``j - kb < anchor_n`` and ``j`` is trusted. ``V(j)`` are rule 5's
    values (rule 5b applied: ``trusted`` is false on an island).
    """
    n = len(V)
    before = []
    carried = 0.0  # sum_{i=j+1..ka} T (f(i) - b_a)
    j = ka
    while j >= 0 and ka - j < anchor_n and trusted[j]:
        before.append(V[j] + carried)
        carried += T * (f[j] - b_a)
        j -= 1
    # a rest start gap's standstill (ka = -1) has no sample before it: no median there
    Va = median(before) if before else float("nan")
    after = []
    carried = 0.0  # sum_{i=kb+1..j} T (f(i) - b_a)
    j = kb
    while j <= n - 1 and j - kb < anchor_n and trusted[j]:
        after.append(V[j] - carried)
        j += 1
        if j <= n - 1:
            carried += T * (f[j] - b_a)
    return Va, median(after)


def intervals(
    state_row: np.ndarray, left_out_row: np.ndarray, z_row: np.ndarray, raw_row: np.ndarray
):
    """Rule 9: (first, last, kind, correction_m) of each interval: the runs of
    ``state != 0`` with only left-out (``E``) samples between them joined into one, from
    the first sample of ``state != 0`` after a sample with ``state = 0`` and ``E`` false
    (or the log's start) to the last one before the next such sample (or the log's end).
    The left-out samples before its first and after its last are in no interval."""
    out = []
    n = len(state_row)
    k = 0
    while k < n:
        if state_row[k] == ADHERED:
            k += 1  # trusted, or left out before the first anomalous sample
            continue
        k0 = k1 = k  # the first anomalous sample, and the last one so far
        while k < n and (state_row[k] != ADHERED or left_out_row[k]):
            if state_row[k] != ADHERED:
                k1 = k
            k += 1
        # k is the next sample with state = 0 and E false (or n); the samples k1+1 .. k-1
        # are left out after the last anomalous one: in no interval
        before = 0.0 if k0 == 0 else z_row[k0 - 1] - raw_row[k0 - 1]
        correction = (z_row[k1] - raw_row[k1]) - before
        kind = "slip" if correction < 0 else "slide"  # a slipping axle over-read
        out.append((k0, k1, kind, float(correction)))
    return out


def fuse_reference(
    counts: list[np.ndarray],
    q: list[float],
    powered: list[bool],
    sample_rate_hz: float,
    accel: np.ndarray | None,
    a_max: float,
    d_max: float,
    p: Params,
    smooth: bool = True,
    braked: list[bool] | None = None,
) -> Output:
    """The whole fusion on unwrapped pulse counts (one array per axle, same length N);
    ``braked`` one bool per axle (``None``: every axle braked, the spec's default)."""
    T = 1.0 / sample_rate_hz
    braked = [True] * len(q) if braked is None else [bool(x) for x in braked]
    if len(braked) != len(q):
        raise ValueError(f"braked: {len(braked)} values for {len(q)} axles")
    # counted from the first sample: n_i(0) = 0, as a streaming unit counts
    n0 = [np.asarray(c, dtype=np.int64) - np.asarray(c, dtype=np.int64)[0] for c in counts]
    y = np.array([q[i] * n0[i].astype(np.float64) for i in range(len(q))])
    f = None if accel is None else np.asarray(accel, dtype=np.float64)
    if smooth:
        # Step 3 rule 0: a counter that never changes while another counts more than 10 m
        moves = [bool(np.any(n0[i] != 0)) for i in range(len(q))]
        furthest = max(q[i] * float(n0[i][-1]) for i in range(len(q)))
        dead = [i for i in range(len(q)) if not moves[i]] if furthest > 10.0 else []
        if not (dead and len(dead) < len(q)):
            dead = []  # rule 0 leaves an axle out only with at least one axle left
        live = [i for i in range(len(q)) if i not in dead]
        # Step 3 rule 0b: over rule 0's live axles, an unpowered counter that counts
        # pulses its wheel does not turn
        faulty = faulty_axles(
            [n0[i] for i in live], [q[i] for i in live], [powered[i] for i in live], T
        )
        faulty = [live[j] for j in faulty] if p.faulty_sensors else []
        if len(faulty) == len(live):
            faulty = []  # no axle would remain: none is left out
        if dead or faulty:
            kept = [i for i in live if i not in faulty]
            part = smoother(
                y[kept],
                [q[i] for i in kept],
                [powered[i] for i in kept],
                f,
                a_max,
                d_max,
                T,
                p,
                braked=[braked[i] for i in kept],
            )
            return with_dead_axles(part, kept, len(q), faulty=faulty, raw=y)
        return smoother(y, q, powered, f, a_max, d_max, T, p, braked=braked)
    n_axles = len(q)
    d = np.zeros_like(y)
    v = np.zeros_like(y)
    a = np.zeros_like(y)
    for i in range(n_axles):
        d[i], v[i], a[i] = observe(y[i], T, p.jerk_rate_std, q[i], start_state(y[i], T, q[i]))
    # streaming rule 0b (reading 50): the jitter check's judgements from the counts alone
    warnings, leave_out = streaming_jitter(n0, q, powered, T, p)
    # its state from r + 1 on by the sign of its over-read at the warning (reading 54)
    leave_out_state = {
        axle: SLIP if over_read > 0 else SLIDE
        for axle, _, over_read in warnings
        if axle in leave_out
    }
    # streaming rule 0 (reading 55): the dead axles' judgements from the counts alone,
    # over the axles rule 0b has not left out
    dead_from, dead_warnings, dead_judgements = streaming_dead(
        y, T, leave_out, p.braking_accel, p.streaming_dead_held
    )
    # the causal filter alone (reading 28), not one of Step 3's passes
    out = causal_filter(
        d,
        v,
        a,
        y,
        q,
        powered,
        f,
        a_max,
        d_max,
        T,
        p,
        braked=braked,
        alone=True,
        leave_out=leave_out,
        leave_out_state=leave_out_state,
        dead_from=dead_from if p.streaming_dead else None,
    )
    out.extra["dead_warnings"] = dead_warnings
    out.extra["dead_judgements"] = dead_judgements
    out.extra["jitter_warnings"] = warnings
    out.extra["faulty_from"] = dict(sorted(leave_out.items()))
    if leave_out:
        out.extra["faulty"] = sorted(leave_out)
    # streaming rule 7 (reading 52): the lower bound holds the driven axles' reading too,
    # from the counts so far; the row's output only (Step 2's record untouched)
    shares, judgements, changes, warned = streaming_share(y, powered, T, leave_out)
    out.extra["reference_share"] = changes
    out.extra["reference_judgements"] = judgements
    out.extra["reference_warning"] = warned
    out.extra["shares"] = np.array(shares)
    if p.streaming_reference:
        lo = out.lo.copy()
        for k, w in enumerate(shares):
            if w > 0:
                lo[k] = lo[k] - w * abs(float(out.distance[k]))
        out.lo = lo
    return out


def with_dead_axles(
    part: Output,
    live: list[int],
    n_axles: int,
    faulty: list[int] | None = None,
    raw: np.ndarray | None = None,
) -> Output:
    """Step 3 rules 0 and 0b: the smoother's output over the axles it ran on (``live``),
    the others put back, unused everywhere and their distance the train's (scale 1): rule
    0's dead ones with state 2 and raw distance 0, rule 0b's ``faulty`` ones with state 1
    and their own counted distance ``raw[i]`` (``y_i - y_i(0)``)."""
    n = part.distance.size
    faulty = [] if faulty is None else list(faulty)

    def rows(have: np.ndarray, fill, dtype, faulty_fill=None) -> np.ndarray:
        full = np.empty((n_axles, n), dtype=dtype)
        for i in range(n_axles):
            if i in live:
                full[i] = have[live.index(i)]
            elif i in faulty:
                full[i] = fill if faulty_fill is None else faulty_fill(i)
            else:
                full[i] = fill
        return full

    scales = np.ones(n_axles)
    for j, i in enumerate(live):
        scales[i] = part.scales[j]
    extra = dict(part.extra)
    if "dead_spans" in extra:  # Step 3 rule 0c's spans (reading 58), by the file's axles
        extra["dead_spans"] = [(live[j], a, b) for j, a, b in extra["dead_spans"]]
        extra["dead_span_rows"] = rows(extra["dead_span_rows"], False, bool)
        extra["dead_span_out_rows"] = rows(extra["dead_span_out_rows"], False, bool)
    return Output(
        distance=part.distance,
        speed=part.speed,
        accel=part.accel,
        lo=part.lo,
        hi=part.hi,
        state=rows(part.state, SLIDE, np.int8, lambda i: SLIP),
        used=rows(part.used, False, bool),
        axle_distance=rows(part.axle_distance, part.distance, np.float64),
        axle_distance_raw=rows(part.axle_distance_raw, 0.0, np.float64, lambda i: raw[i]),
        scales=scales,
        left_out=rows(part.left_out, True, bool),  # its distance is the train's
        extra={
            **extra,
            "dead": [i for i in range(n_axles) if i not in live and i not in faulty],
            "faulty": sorted(faulty),
        },
    )


def faulty_axles(counts: list[np.ndarray], q: list[float], powered: list[bool], T: float):
    """Step 3 rule 0b on counter axles (counts counted from 0, pulse distances ``q``):
    the indices of the unpowered axles whose jitter ratio is at least 2, own jitter at
    least 0.25 pulse^2 and over-read at least 0.01 over at least 20 moving seconds (none
    with fewer than two axles). Written out sample by sample, as the spec reads."""
    n_axles = len(counts)
    if n_axles < 2:
        return []
    m = max(5, round(1 / T))
    N = len(counts[0])
    # the increments dn_i(k) = n_i(k) - n_i(k-1), k = 1 .. N-1
    increments = []
    for i in range(n_axles):
        c = [int(x) for x in counts[i]]
        increments.append([c[k] - c[k - 1] for k in range(1, N)])
    # whole blocks of m (the first k = 1 .. m), the last partial block dropped
    n_blocks = (N - 1) // m
    jitters = []  # per moving second: [v_i for each axle]
    sums = []  # per moving second: [S_i for each axle]
    for b in range(n_blocks):
        blocks = [increments[i][b * m : (b + 1) * m] for i in range(n_axles)]
        S = [float(sum(block)) for block in blocks]
        if not all(S[i] / m > 1.0 for i in range(n_axles)):
            continue  # not a moving second: some axle's mean increment is 1 pulse or less
        jitters.append([block_jitter(block, m) for block in blocks])
        sums.append(S)
    if len(jitters) < 20:
        return []  # fewer than 20 moving seconds
    out = []
    for i in range(n_axles):
        if powered[i]:
            continue  # the rule is for unpowered axles
        ratio, jitter, over_read = jitter_figures(list(zip(jitters, sums, strict=True)), q, i)
        if ratio >= 2.0 and jitter >= 0.25 and over_read >= 0.01:
            out.append(i)
    return out


#: the streaming jitter check (docs/fusion.md, Streaming): its window of moving seconds,
#: a judgement every JUDGE_EVERY of them once JUDGE_FROM are in it, a warning after
#: WARN_AFTER flagged judgements in a row
WINDOW_S, JUDGE_EVERY, JUDGE_FROM, WARN_AFTER = 300, 20, 120, 3


def jitter_figures(
    seconds: list[tuple[list[float], list[float]]], q: list[float], i: int
) -> tuple[float, float, float]:
    """Rule 0b's figures of axle ``i`` over moving ``seconds`` (each the axles' jitters
    ``v`` and counts ``S``; ``q`` the pulse distances): the median of its per-second
    jitter ratio to the other axles' median (``max(., 1e-3)``), the median of its own
    jitter, and the median of its counted distance over the others' median, less 1."""
    n_axles = len(q)
    ratios, own, over = [], [], []
    for v, S in seconds:
        others_v = median([v[j] for j in range(n_axles) if j != i])
        ratios.append(v[i] / max(others_v, 1e-3))
        own.append(v[i])
        others_d = median([q[j] * S[j] for j in range(n_axles) if j != i])
        over.append(q[i] * S[i] / others_d)
    return median(ratios), median(own), median(over) - 1.0


def block_jitter(block: list[int], m: int) -> float:
    """Rule 0b's jitter ``v_i`` of one block: the sum of the squared residuals of its
    ``m`` increments about their least-squares straight line over the block's sample
    index ``0 .. m-1``, divided by ``m - 2``."""
    xs = [float(x) for x in range(m)]
    x_mean = sum(xs) / m
    y_mean = sum(block) / m
    sxx = sum((x - x_mean) ** 2 for x in xs)
    sxy = sum((x - x_mean) * (yv - y_mean) for x, yv in zip(xs, block, strict=True))
    c1 = sxy / sxx
    c0 = y_mean - c1 * x_mean
    residuals = [yv - (c0 + c1 * x) for x, yv in zip(xs, block, strict=True)]
    return sum(r * r for r in residuals) / (m - 2)


def streaming_jitter(
    counts: list[np.ndarray], q: list[float], powered: list[bool], T: float, p: Params
) -> tuple[list[tuple[int, int, float]], dict[int, int]]:
    """The streaming jitter check and streaming rule 0b (docs/fusion.md, Streaming;
    reading 50) on counter axles counted from 0, second by second as a streaming unit
    sees them, from the counts alone.

    Each whole block of ``m = max(5, round(1 / T))`` increments from the first (rows
    ``1 + b m .. (b + 1) m``) in which every axle's mean increment is above 1 pulse is a
    moving second, ending at row ``r = (b + 1) m``; the window holds the last 300 of
    them. At the 120th moving second and every 20th after it the window is judged: axle
    ``i`` is flagged when its jitter ratio (the median over the window of ``v_i /
    max(median_{j != i} v_j, 1e-3)``) is at least 2 and its own jitter (the median of
    ``v_i``) at least 0.25 pulse^2; its over-read is the median of ``q_i S_i /
    median_{j != i} (q_j S_j)`` less 1 (rule 0b's). An axle flagged at three judgements
    in a row is warned of, once. An unpowered one warned of with an over-read of at least
    0.01 either way at that judgement (``|over-read| >= 0.01``, reading 54: spurious pulses
    or dropped ones), while at least one other axle is still in the fusion, is left out
    from row ``r + 1`` (if the log has one).

    Returns the warnings ``(axle, r, over_read)`` in order and the axles left out, axle
    -> first row left out (its state after, by the sign of its warning's over-read, is
    the caller's). Nothing with fewer than two axles (the batch check's "at least
    two counter axles"); ``Params.streaming_faulty`` False leaves nothing out (the
    warnings stay); ``Params.streaming_under_read`` False leaves out over-reading axles
    only (reading 50).
    """
    n_axles = len(counts)
    if n_axles < 2:
        return [], {}
    m = max(5, round(1 / T))
    N = len(counts[0])
    c = [[int(x) for x in counts[i]] for i in range(n_axles)]
    window: list[tuple[list[float], list[float]]] = []  # (v, S) per moving second
    seen = 0  # moving seconds so far
    in_a_row = [0] * n_axles
    warned = [False] * n_axles
    warnings: list[tuple[int, int, float]] = []
    left_out: dict[int, int] = {}
    for b in range((N - 1) // m):
        r = (b + 1) * m  # the row that ends this second: its last increment is r - 1 -> r
        blocks = [[c[i][k] - c[i][k - 1] for k in range(1 + b * m, r + 1)] for i in range(n_axles)]
        S = [float(sum(block)) for block in blocks]
        if not all(S[i] / m > 1.0 for i in range(n_axles)):
            continue  # not a moving second
        window.append(([block_jitter(block, m) for block in blocks], S))
        if len(window) > WINDOW_S:
            window.pop(0)
        seen += 1
        if seen < JUDGE_FROM or seen % JUDGE_EVERY:
            continue
        # a judgement, after row r's Step 2, over the window (>= 120 >= 20 seconds)
        for i in range(n_axles):
            ratio, jitter, over_read = jitter_figures(window, q, i)
            flagged = ratio >= 2.0 and jitter >= 0.25
            in_a_row[i] = in_a_row[i] + 1 if flagged else 0
            if in_a_row[i] < WARN_AFTER or warned[i]:
                continue
            warned[i] = True
            warnings.append((i, r, over_read))
            still_in = [j for j in range(n_axles) if j != i and j not in left_out]
            # at least 0.01 either way (reading 54), or over-reading alone as before
            off = abs(over_read) >= 0.01 if p.streaming_under_read else over_read >= 0.01
            if p.streaming_faulty and not powered[i] and off and still_in and r + 1 <= N - 1:
                left_out[i] = r + 1
    return warnings, left_out


def streaming_share(
    y: np.ndarray | list[list[float]],
    powered: list[bool],
    T: float,
    leave_out: dict[int, int] | None = None,
    count: int = SPAN_COUNT,
) -> tuple[list[float], list[tuple[int, float, float]], list[tuple[int, float]], int | None]:
    """Streaming rule 7 (docs/fusion.md, Streaming; reading 52): the share ``w`` of
    ``|D|`` by which the causal filter's lower bound widens at each row, from the measured
    distances ``y`` (n_axles, N; counted from the first row, count times ``q_i``) alone.

    Row by row, as a streaming unit sees them, over the axles still in the fusion
    (``leave_out``: streaming rule 0b's axle -> first row left out): ``r(k)`` the mean of
    the free-rolling axles' ``y_i(k)`` (their sum in axle order over their number),
    ``R(k)`` its running maximum from the start row ``k0``, edge ``e_j`` the first row
    from ``k0`` with ``R >= R(k0) + 50 j`` (``e_0 = k0``); a span between consecutive
    edges counts where ``ref_j = r(e_j) - r(e_{j-1}) > 25`` m (strict, as the words of
    the rule), and gives each driven axle whose step over it is above 0 a factor, its
    step over ``ref_j``. Judged after each row ``r`` that is a multiple of ``m = max(5,
    round(1 / T))``, ``r >= m``, over the spans whose edges are at rows ``<= r``: ``f_i``
    the median of axle ``i``'s factors where it has at least ``count`` (20: 1 km), ``s_d``
    the median of those (none: ``w`` unchanged); ``w = 1 - s_d`` where ``1 - s_d >=
    REFERENCE_SPLIT``, else 0, in force from row ``r + 1``. Where rule 0b leaves an axle
    out after row ``r`` no judgement is made there; the check starts again from ``k0 = r +
    1`` with the axles then in, ``w = 0`` from that row; with one kind of axle left (or
    none at the start), ``w = 0`` for good. ``count`` (``SPAN_COUNT`` by default) only
    for a hand test on fewer spans.

    Returns ``w`` per row, every judgement as ``(r, s_d, w)`` (``s_d`` NaN where no axle
    had enough factors), the changes of ``w`` as ``(r, w)`` (``r`` the judgement's row, or
    the row before a restart; ``w`` in force from ``r + 1``), and the row of the first
    judgement with ``w > 0`` (the warning), or None.
    """
    y = [[float(x) for x in row] for row in np.asarray(y, dtype=np.float64)]
    n_axles = len(y)
    n = len(y[0]) if n_axles else 0
    leave_out = {} if leave_out is None else dict(leave_out)
    m = max(5, round(1 / T))
    axles = list(range(n_axles))
    w = 0.0
    shares = [0.0] * n
    judgements: list[tuple[int, float, float]] = []
    changes: list[tuple[int, float]] = []
    warned: int | None = None
    # the check's record since its start row k0 (set at row 0 and at each restart)
    free: list[int] = []
    driven: list[int] = []
    k0 = -1
    edges: list[int] = []
    top0 = top = 0.0  # R(k0) and R(k)
    mark = 1
    factors: dict[int, list[float]] = {}
    r_row: dict[int, float] = {}  # r(k) at the rows that are edges

    def start(k: int) -> None:
        nonlocal free, driven, k0, edges, mark, factors, r_row
        free = [i for i in axles if not powered[i]]
        driven = [i for i in axles if powered[i]]
        k0 = k
        edges = []
        mark = 1
        factors = {i: [] for i in driven}
        r_row = {}

    start(0)
    for k in range(n):
        gone = sorted(i for i, row in leave_out.items() if row == k)
        if gone:
            # rule 0b left these out after row k - 1: the check starts again from k
            axles = [i for i in axles if i not in gone]
            start(k)
            if w != 0.0:
                changes.append((k - 1, 0.0))
            w = 0.0
        shares[k] = w
        if not free or not driven:
            continue  # one kind only: w = 0 for good (until nothing else could change it)
        r = sum(y[i][k] for i in free) / len(free)
        if k == k0:
            top0 = top = r
            edges.append(k)
            r_row[k] = r
        top = max(top, r)
        while top >= top0 + 50.0 * mark:
            # edge e_mark at row k; the span from the edge before it
            prev = edges[-1]
            edges.append(k)
            r_row[k] = r
            mark += 1
            ref = r - r_row[prev]
            if ref > SPAN_MIN_M:
                for i in driven:
                    step = y[i][k] - y[i][prev]
                    if step > 0:
                        factors[i].append(step / ref)
        if k < m or k % m or (k + 1) in leave_out.values():
            continue  # no judgement at this row
        have = [median(factors[i]) for i in driven if len(factors[i]) >= count]
        if not have:
            judgements.append((k, math.nan, w))
            continue  # none: no judgement changes w
        s_d = median(have)
        new = 1 - s_d if 1 - s_d >= REFERENCE_SPLIT else 0.0
        judgements.append((k, s_d, new))
        if new != w:
            changes.append((k, new))
        w = new
        if w > 0 and warned is None:
            warned = k
    return shares, judgements, changes, warned


def streaming_dead(
    y: np.ndarray | list[list[float]],
    T: float,
    leave_out: dict[int, int] | None = None,
    braking_accel: float = 0.1,
    held: bool = True,
) -> tuple[
    dict[int, tuple[frozenset[int], bool, frozenset[int]]],
    list[tuple[int, int, int, int]],
    list[tuple[int, frozenset[int], bool]],
]:
    """Streaming rule 0 (docs/fusion.md, Streaming; reading 55): the dead axles'
    judgements from the measured distances ``y`` (n_axles, N; counted from the first row,
    count times ``q_i``) alone, row by row as a streaming unit sees them.

    After each row ``r`` that is a multiple of ``m = max(5, round(1 / T))``, ``r >= m``,
    over the fusion's axles (those streaming rule 0b, ``leave_out``: axle -> first row
    left out, has not left out by row ``r``): each axle ``j`` keeps a row ``c_j`` (0 at
    first) and every axle's ``y_i(c_j)``; where ``y_j(r) != y_j(c_j)``, ``c_j = r`` and the
    ``y_i(r)`` are kept, and a dead ``j`` is alive again; then each axle ``j`` not dead
    (before this row's judgements) with ``c_j < r`` is dead if more than half of the
    fusion's other axles not dead before this row's judgements have ``|y_i(r) - y_i(c_j)|
    > DEAD_MOVE_M`` (none: not dead); all judged together.

    The *out* axles (docs/fusion.md 6bae57c; Step 2's parameters are those of the fusion's
    axles not out): the train brakes at a judgement row ``r >= 4m`` where the
    :func:`median`, over the fusion's axles not dead before this row's judgements that
    counted at ``r`` (``c_i = r``; none: it does not brake), of ``(y_i(r) - y_i(r - m)) -
    (y_i(r - 3m) - y_i(r - 4m))`` is below ``-3 braking_accel (m T)^2`` (strict; before
    ``4m`` it does not). An axle judged dead at ``r`` is out from row ``r + 1`` where
    ``c_j = 0`` or the train did not brake at row ``c_j``; else it is held (dead, not out)
    and becomes out from the row after the first judgement row at which the train moves
    (some of the fusion's axles not dead after that row's judgements have ``c_i`` that
    row) that comes after a judgement row, later than its own, at which it stood (none
    did), it dead throughout. An axle alive again is no longer out. ``held`` False (not a
    setting of the spec): every dead axle out at once, as 68e7eb2 read.

    The changes hold from row ``r + 1`` on; where an axle judged dead at ``r`` has ``c_j =
    0``, Step 2 starts again after row ``r``. Nothing with fewer than two axles.

    Returns the changes as row ``r + 1`` -> (the dead axles from that row on, whether Step
    2 starts again, the out axles from that row on) at each row where the dead or the out
    set changes or Step 2 starts again (none for a judgement at the last row), the
    warnings ``(axle, r, ran, others)`` (the first time each axle is judged dead: its row,
    how many of the others ran 10 m, of how many), and every judgement that changed the
    dead set or restarted as ``(r, dead after it, restart)`` (the out set is in the
    changes alone).
    """
    y = [[float(x) for x in row] for row in np.asarray(y, dtype=np.float64)]
    n_axles = len(y)
    if n_axles < 2:
        return {}, [], []
    N = len(y[0])
    leave_out = {} if leave_out is None else dict(leave_out)
    m = max(5, round(1 / T))
    c = [0] * n_axles  # the row each axle last counted at, of the judgement rows
    kept = [[y[i][0] for i in range(n_axles)] for _ in range(n_axles)]  # y_i(c_j) per j
    dead: set[int] = set()
    out: set[int] = set()  # the dead axles Step 2's parameters leave out (6bae57c)
    stood: set[int] = set()  # held dead axles that have stayed dead through a standing row
    brakes_at: dict[int, bool] = {}  # the braking test at each judgement row
    warned: set[int] = set()
    changes: dict[int, tuple[frozenset[int], bool, frozenset[int]]] = {}
    warnings: list[tuple[int, int, int, int]] = []
    judgements: list[tuple[int, frozenset[int], bool]] = []
    for r in range(m, N, m):
        # the fusion's axles at this row: rule 0b's judgement at r comes after this one
        fusion = [i for i in range(n_axles) if leave_out.get(i, N + 1) > r]
        before = set(dead)
        out_before = set(out)
        revived = set()
        for j in fusion:
            if y[j][r] != y[j][c[j]]:  # it counted since c_j
                c[j] = r
                kept[j] = [y[i][r] for i in range(n_axles)]
                if j in before:
                    revived.add(j)
        # the braking test at r (6bae57c): over the axles not dead before this row's
        # judgements that counted at r, their last second against the one 3 s before it
        counted = [i for i in fusion if i not in before and c[i] == r]
        brakes_at[r] = bool(
            r >= 4 * m
            and counted
            and median(
                [(y[i][r] - y[i][r - m]) - (y[i][r - 3 * m] - y[i][r - 4 * m]) for i in counted]
            )
            < -3 * braking_accel * (m * T) ** 2
        )
        newly: list[tuple[int, int, int]] = []
        for j in fusion:
            if j in before or c[j] >= r:
                continue
            others = [i for i in fusion if i != j and i not in before]
            ran = sum(1 for i in others if abs(y[i][r] - kept[j][i]) > DEAD_MOVE_M)
            if others and 2 * ran > len(others):
                newly.append((j, ran, len(others)))
        dead = (before - revived) | {j for j, _, _ in newly}
        restart = any(c[j] == 0 for j, _, _ in newly)
        for j, ran, others in newly:
            if j not in warned:
                warned.add(j)
                warnings.append((j, r, ran, others))
        # out (6bae57c): an axle alive again is no longer out; one judged dead here is out
        # where it never counted or the train did not brake at its row c_j
        out -= revived
        stood -= revived
        for j, _, _ in newly:
            if not held or c[j] == 0 or not brakes_at[c[j]]:
                out.add(j)
        # a held axle (dead through this row, not out) whose train stood at an earlier
        # judgement row while it was dead is out where the train moves at this one
        # (some of the fusion's axles not dead after this row's judgements counted here)
        moves = any(c[i] == r for i in fusion if i not in dead)
        for j in sorted((before & dead) - out):
            if j in stood and moves:
                out.add(j)
                stood.discard(j)
            elif not moves:
                stood.add(j)
        if dead != before or restart:
            judgements.append((r, frozenset(dead), restart))
        changed = dead != before or restart or out != out_before
        if changed and r + 1 <= N - 1:
            changes[r + 1] = (frozenset(dead), restart, frozenset(out))
    return changes, warnings, judgements


def dead_axles(counts: list[np.ndarray], D: np.ndarray) -> list[int]:
    """Rule 10: the axles whose count never changes while D grows by more than 10 m."""
    grew = D[-1] - D[0] > 10.0  # reading 11: over the whole log
    return [i for i, c in enumerate(counts) if grew and np.all(np.asarray(c) == c[0])]
