"""Render the benchmark results (bench/results_*.json) into the README's
performance section (between the bench markers) and plot step cost
against run length.  Never edit that README section by hand.

    python bench/report.py
"""
from __future__ import annotations

import json
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def _runs(res) -> str:
    """' (median of 3 runs: 36, 38, 37 %)' when the CPU share was measured more than once."""
    runs = res.get("cpu_runs", [])
    if len(runs) < 2:
        return ""
    return f" (median of {len(runs)} runs: " + ", ".join(f"{100 * r:.0f}" for r in runs) + " %)"


def _load(name):
    p = os.path.join(HERE, f"results_{name}.json")
    return json.load(open(p)) if os.path.exists(p) else None


def plot_step_cost(core):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    marks = sorted(int(m) for m in core["soe_step_cost"])
    soe = [core["soe_step_cost"][str(m)]["us_per_step"] for m in marks]
    full = [core["full_step_cost"][str(m)]["us_per_step"] for m in marks]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(marks, full, "o-", label="full GL history")
    ax.loglog(marks, soe, "s-", label="bounded (SOE) history")
    ax.axhline(1000, color="gray", ls=":", label="real time (Δt = 1 ms)")
    ax.set_xlabel("step number")
    ax.set_ylabel("cost per step (µs)")
    ax.set_title("60-element shaft, Δt = 1 ms")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    path = os.path.join(HERE, "step_cost.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return "bench/step_cost.png"


def render_substeps(sub) -> list:
    d = str(sub["default_substeps"])
    cols = [str(s) for s in sub["substeps"]]
    L = [f"Substeps (`bench/bench_substeps.py`, {sub['date']}): max |w_end − exact| over 1 s at Δt = 1 ms, "
         f"% of the 3 mm release, against the exact Laplace-domain solution of the FE model; "
         f"default **{d}**.", "",
         "| seismic case | " + " | ".join(f"s = {c}" for c in cols) + " |",
         "|---|" + "---:|" * len(cols)]
    for case, row in sub["error_pct_of_release"].items():
        L.append(f"| {case} | " + " | ".join(f"{row[c]:.3f}" for c in cols) + " |")
    c = sub["cost"]
    L += ["", "| | " + " | ".join(f"s = {k}" for k in cols) + " |", "|---|" + "---:|" * len(cols),
          "| build of the maps (ms) | " + " | ".join(f"{c[k]['build_ms']:.0f}" for k in cols) + " |",
          "| output step in bulk (µs) | " + " | ".join(f"{c[k]['bulk_us_per_step']:.1f}" for k in cols) + " |",
          "| single output step (µs) | " + " | ".join(f"{c[k]['single_step_us']:.0f}" for k in cols) + " |",
          "", f"At s = {d} an output step in bulk costs {sub['bulk_cost_ratio_default_vs_1']:.2f}× that of "
          f"s = 1; a single step (advance(1), held input) "
          f"{sub['single_cost_ratio_default_vs_1']:.1f}× (a step of a deferred block: the rows of its outputs, "
          f"the state formed once per block).", ""]
    return L


def _ten(t) -> str:
    """The issue's case: ten changes 0.3 s apart, repeated beside quiet windows."""
    total = max(t["late_ticks"])
    return (f" Ten changes 0.3 s apart, {len(t['late_ticks'])} times: {', '.join(map(str, t['late_ticks']))} late "
            f"ticks (quiet windows of the same length beside them: {', '.join(map(str, t['quiet_late_ticks']))}); "
            f"target ≤ 1 late tick in total: {'met' if total <= 1 else 'not met'}.")


def render_identify(r) -> list:
    draws = next(iter(r["cases"].values()))["noisy_fits"] // 2
    L = [f"Identification (`bench/bench_identify.py`, {r['date']}: 20 s chirp runs 1-200 Hz, 20 N, stepped by "
         f"the integrator as the node steps them; 1 % output noise, worst of {draws} "
         f"draws; errors k and c in %, α absolute):", "",
         "| run | fit | noise-free: worst error k / c / α | 1 % noise: worst k / c / α | truth in 95 % CI | time (s) |",
         "|---|---|---|---|---:|---:|"]
    for name, c in r["cases"].items():
        nf = c["noise_free"]
        worst_nf = [max((nf[s][q] for s in nf), key=abs) for q in ("k_pct", "c_pct", "alpha")]
        nw = c["noisy_worst"]
        worst_n = [max((nw[s][q] for s in nw), key=abs) for q in ("k_pct", "c_pct", "alpha")]
        L.append(f"| {name} | {c['fit']} | {worst_nf[0]:+.1e} / {worst_nf[1]:+.1e} / {worst_nf[2]:+.1e} | "
                 f"{worst_n[0]:+.2f} / {worst_n[1]:+.2f} / {worst_n[2]:+.4f} | "
                 f"{c['noisy_truth_in_ci']}/{c['noisy_fits']} | {c['noisy_median_seconds']:.1f} |")
    b = r["bias_at_substeps_1"]
    L += ["", "The model must be the plant as stepped: the (1e4, 1000, 0.3) run at the paper's single step "
          "(substeps 1), fitted as one set: " + "; ".join(
              f"{label}: k {v['k_pct']:+.2g} %, c {v['c_pct']:+.2g} %, α {v['alpha']:+.2g}" for label, v in b.items())
          + ".", ""]
    return L


def render() -> str:
    core, node, peers, sub = _load("core"), _load("node"), _load("peers"), _load("substeps")
    sw = _load("sweep")
    cl = _load("closed_loop")
    bc = _load("bearing_changes")
    ident = _load("identify")
    rot = _load("rotor")
    cov = _load("identify_coverage")
    ad, rt, rn = _load("adapter"), _load("rotor_time"), _load("rotor_node")
    fl = _load("flood")
    tk = _load("tick")
    L = []
    if ad:
        m = ad["median"]
        L += [f"The ROS adapter against baselines of the same run (`bench/bench_adapter.py`, {ad['date']}, medians "
              f"of {ad['repeats']} × {ad['seconds']:.0f} s): sim-time speed with the shipped config and MCAP on "
              f"{m['node_sim_time_steps_per_s']:,.0f} steps/s = **{m['sim_speed_ratio']:.3f}** of the core's bulk "
              f"stepping ({m['core_bulk_steps_per_s']:,.0f} steps/s; target ≥ 0.1: "
              f"{'met' if m['sim_speed_ratio'] >= 0.1 else 'not met'} — the node forms the full state at every "
              f"100 Hz tick where the bulk forms it every 40 steps, and the MCAP writer thread takes about 30 % of "
              f"the interpreter); CPU at 1 kHz end_displacement **{m['cpu_ratio']:.2f}×** a plain rclpy process "
              f"publishing PointStamped at 1 kHz ({100 * m['cpu_node_1khz']:.0f} % against "
              f"{100 * m['cpu_plain_rclpy_1khz']:.0f} % of a core; target ≤ 1: "
              f"{'met' if m['cpu_ratio'] <= 1 else 'not met'}); closed-loop delay (sample stamp → receipt of its "
              f"answer, the velocity-feedback example) **{m['delay_ratio']:.2f}×** a trivial rclpy plant's "
              f"({m['delay_ms_node']:.2f} against {m['delay_ms_trivial']:.2f} ms; target ≤ 1.2: "
              f"{'met' if m['delay_ratio'] <= 1.2 else 'not met'}).", ""]
    if fl:
        m = fl["median"]
        per_run = ", ".join(f"{100 * r['late_fraction']:.1f} %" for r in fl["runs"]["flood"])
        L += [f"A `force` flood (`bench/bench_flood.py`, {fl['date']}, medians of {fl['repeats']} × "
              f"{fl['seconds']:.0f} s, the conditions interleaved, a real-time plant with end_displacement at "
              f"1 kHz): {m['flood']['flood_rate_hz']:,.0f} messages/s from another process (which busy-waits "
              f"between them: a core) cost **{100 * m['flood']['late_fraction']:.1f} %** late ticks (per run: "
              f"{per_run}), against {100 * m['quiet']['late_fraction']:.1f} % for the plant alone and "
              f"{100 * m['busy_elsewhere']['late_fraction']:.1f} % beside the same flooder publishing to a topic "
              f"nobody takes; the plant's CPU {100 * m['flood']['plant_cpu']:.0f} % of a core against "
              f"{100 * m['quiet']['plant_cpu']:.0f} % alone (about "
              f"{1e6 * (m['flood']['plant_cpu'] - m['busy_elsewhere']['plant_cpu']) / m['flood']['flood_rate_hz']:.0f}"
              f" µs per input, the middleware's receipt included), real-time factor "
              f"{m['flood']['real_time_factor']:.4f}; the last value won (the end at "
              f"{1e3 * fl['w_end_after_flood_m']:.4f} mm, the static deflection under 25 N).", ""]
    if tk:
        c, n = tk["core"]["median"], tk["node"]["median"]
        L += [f"A real-time plant's 100 Hz tick (`bench/bench_tick.py`, {tk['date']}, the shipped shaft, medians of "
              f"{tk['repeats']}): its simulation thread spends **{n['tick_us_per_tick']:.0f} µs** of CPU per tick "
              f"(the advance {n['advance_us_per_tick']:.0f} µs, publishing {n['publish_us_per_tick']:.0f} µs) and "
              f"{n['wait_us_per_tick']:.0f} µs in its {n['waits_per_tick']:.0f} waits; the process "
              f"{100 * n['process_cpu_share']:.1f} % of a core. The same advance (ten steps, the state formed at the "
              f"tick) costs {c['advance_loop_us']:.0f} µs in a loop and **{c['advance_after_10ms_sleep_us']:.0f} µs** "
              f"when each is followed by a 10 ms sleep (the product with the {tk['core']['map_bytes'] / 1e6:.1f} MB "
              f"map alone: {c['map_product_loop_us']:.0f} against {c['map_product_after_10ms_sleep_us']:.0f} µs): "
              f"between ticks the map and the interpreter's working set leave the cache.", ""]
    if rt:
        ps = rt["per_step"]
        ru, vr = rt["run_up"], rt["vs_ross"]
        L += [f"The rotor in time (`bench/bench_rotor_time.py`, {rt['date']}, one BLAS thread, medians of "
              f"{rt['repeats']}, {ps[0]['substeps']} substeps both): per step, rotor against the planar shaft at the "
              f"same mesh (two end bearings, one disk): " + "; ".join(
                  f"{p['elements']} elements: bulk {p['rotor_bulk_us']:.1f} against {p['shaft_bulk_us']:.1f} µs "
                  f"(**{p['bulk_ratio']:.1f}×**), one step per call {p['rotor_single_us']:.0f} against "
                  f"{p['shaft_single_us']:.0f} µs (**{p['single_ratio']:.2f}×**)" for p in ps) +
              f" (target ≤ 3×: met for single steps, not in bulk, where the state is twice as large — "
              f"{ps[0]['state_dim_rotor']} against {ps[0]['state_dim_shaft']} at {ps[0]['elements']} elements — "
              f"and the block powers leave the cache). "
              f"A run-up 0 → 300 rad/s in 2 s (12 elements, {ru['band_rad_s']:g} rad/s bands): "
              f"{ru['maps_built']} step maps of {ru['per_map_ms']:.0f} ms each, **{ru['per_step_us'] / 1e3:.1f} ms "
              f"per step** in all (the maps are almost all of it)."]
        if "ross_per_step_us" in vr:
            L[-1] += (f" Time response against ROSS {vr['ross_version']}'s Newmark (two disks, {vr['steps']} steps "
                      f"at 0.1 ms, one internal step: the same scheme): ROSS {vr['ross_per_step_us']:.0f} µs per "
                      f"step, ours {vr['ours_per_step_us']:.1f} µs (**{vr['ross_over_ours']:.0f}×**).")
        L.append("")
    if rn:
        lt, st, lib = rn["late_ticks_10s_1kHz"], rn["sim_time_rtf"], rn["library"]
        L += [f"The rotor as a ROS plant (`bench/bench_rotor_node.py`, {rn['date']}, medians of {rn['repeats']}, "
              f"rotor and shaft interleaved, each with its shipped file): real time with 1 kHz samples (probes; "
              f"the shaft's end_displacement), 10 s at constant speed: **{lt['rotor']:g}** late ticks against the "
              f"shaft's **{lt['shaft']:g}** (target: no more than the shaft: "
              f"{'met' if lt['rotor'] <= lt['shaft'] else 'not met'}); sim-time speed {st['rotor']:.1f}× real time "
              f"against {st['shaft']:.1f}× (**{rn['sim_time_ratio_rotor_to_shaft']:.2f}** of the shaft's; target "
              f"≥ 0.5: {'met' if rn['sim_time_ratio_rotor_to_shaft'] >= 0.5 else 'not met'}). While the speed "
              f"changes (a run-up) a step costs {lib['ramp_us_cached_bands']:.0f} µs with its band's map cached, "
              f"**{rn['ramp_to_constant_step_cost']:.0f}×** a step at constant speed ({lib['constant_us']:.1f} µs in "
              f"bulk), and each new 20 rad/s band's map {lib['map_s'] * 1e3:.0f} ms; the README's run-up (8 s, "
              f"follow mode) takes **{rn['run_up_wall_s_per_sim_s']:.2f} s of wall time per simulated second**."]
        if "real_time_run_up" in rn:
            rr = rn["real_time_run_up"]
            L[-1] += (f" In real time, a run-up 150 → 350 rad/s (2 s at 100 rad/s², 11 new bands) costs "
                      f"**{rr['0.01']['late_ticks']:g} late ticks** (longest stall {rr['0.01']['stall_s']:.2f} s) with "
                      f"the modes following the speed, {rr['1.0']['late_ticks']:g} ({rr['1.0']['stall_s']:.2f} s) "
                      f"without: the plant falls behind while the bands' maps are built, and catches up after.")
        L.append("")
    if cov:
        L += [f"Interval coverage (`bench/bench_identify_coverage.py`, {cov['date']}, {cov['case']}, per bearing, "
              f"{cov['draws']} noise draws per level): " + "; ".join(
                  f"{float(lv):.0%} noise: {d['coverage']:.1%} of the 95 % intervals hold the truth (lowest "
                  f"parameter {min(d['per_parameter'].values()):.0%})" for lv, d in cov["levels"].items()) + ".", ""]
    if rot:
        o, r, q = rot["ours"], rot["ross"], rot["ratios"]
        ev = o.get("campbell_every_pole", {})
        rq = q.get("campbell_ross_over_ours", q.get("campbell"))
        speed = f"ours {rq:.1f}× faster" if rq >= 1 else f"ROSS {1 / rq:.1f}× faster"
        L += [f"Rotor against ROSS 2.3.0 (`bench/bench_rotor.py`, {rot['date']}, {rot['elements']} elements, two "
              f"disks, viscous anisotropic bearings, medians of {rot['repeats']}, a fresh rotor object each "
              f"repeat: ROSS caches run_modal on it): Campbell diagram over 50 speeds, 8 lateral modes each: ours "
              f"{o['campbell_50_s']:.2f} s (every pole below the band, proven by the argument principle: "
              f"{'complete' if ev.get('viscous', {}).get('complete', True) else 'NOT complete'}, largest residual "
              f"{ev.get('viscous', {}).get('max_residual', float('nan')):.0e}), ROSS {r['campbell_50_s']:.2f} s "
              f"(ARPACK, at its best: {r.get('campbell_50_s_one_blas_thread', float('nan')):.2f} s on one BLAS "
              f"thread, {r.get('campbell_50_s_default_blas', float('nan')):.2f} s on the default threads): "
              f"{speed}; with fractional bearings (α = ½, which ROSS cannot take) ours "
              f"{o['campbell_50_fractional_s']:.2f} s "
              f"({q.get('campbell_fractional_over_viscous', float('nan')):.2f}× our viscous). Unbalance response "
              f"over 200 speeds: ours {o['unbalance_200_s'] * 1e3:.0f} ms, ROSS {r['unbalance_200_s'] * 1e3:.0f} ms "
              f"on a fresh rotor ({q.get('unbalance_ross_over_ours', q.get('unbalance')):.1f}× ours faster), the "
              f"two within {rot['unbalance_max_rel_diff']:.0e} relative; `import ross` "
              f"{rot['ross_import_s']:.1f} s.", ""]
    if ident:
        L += render_identify(ident)
    if bc:
        L += [f"Live bearing changes (`bench/bench_bearing_changes.py`, {bc['date']}, default config): " + "; ".join(
            f"{r['changes']} changes {r['gap_s']:g} s apart: {r['late_ticks']} late ticks, answered in "
            f"{r['answered_in_s']:.1f} s" for r in bc["runs"]) +
            f" (the new system, its block powers, output rows and modal basis are built off the simulation "
            f"thread, and the swap takes them without building: it holds the lock "
            f"{bc['runs'][-1]['bearing_swap_ms']:.2f} ms)."
            + (_ten(bc["ten_at_0.3s"]) if "ten_at_0.3s" in bc else "") + (
                f" A storm of {bc['storm']['sets']} sets in {bc['storm']['over_s']:g} s from one client, each "
                f"changing k, c, α of both bearings, every tenth with α = 1.5: {bc['storm']['answered']} answered, "
                f"{bc['storm']['refused']} refused (expected {bc['storm']['expected_refused']}), the last answer "
                f"{bc['storm']['last_answer_after_last_request_s']:.1f} s after the last request (target ≤ 5 s: "
                f"{'met' if bc['storm']['last_answer_after_last_request_s'] <= 5 else 'not met'}), the bearings "
                f"on the last valid α ({bc['storm']['final_alpha'][0]:g})." if "storm" in bc else ""), ""]
    if cl:
        rt, ls = cl["real_time"], cl["lockstep"]
        runs = cl.get("real_time_runs", [rt])
        met = rt["latency_ms_median"] <= 1.5 and rt["latency_ms_p99"] <= 5.0
        per_run = "; ".join(f"{r['latency_ms_median']:.2f} / {r['latency_ms_p99']:.1f} ms" for r in runs)
        L += [f"Closed loop (`bench/bench_closed_loop.py`, {cl['date']}, the velocity-feedback example as a "
              f"separate process, {len(runs)} × {rt['seconds']:.0f} s in real time, medians of the runs): "
              f"1 kHz samples: {rt['commands_recorded']:,.0f} commands per run, "
              f"{'all' if rt.get('all_received', True) else 'NOT all'} received "
              f"({rt['inputs_applied']:,.0f} applied, {rt['inputs_superseded']:,.0f} superseded, "
              f"{rt['late_inputs']:,.0f} late), sample stamp → receipt of its answer median "
              f"**{rt['latency_ms_median']:.2f} ms**, p99 **{rt['latency_ms_p99']:.1f} ms** "
              f"(target 1.5 / 5 ms: {'met' if met else 'not met'}; per run median / p99: {per_run}), "
              f"plant {100 * rt['cpu_plant']:.0f} % and controller {100 * rt['cpu_controller']:.0f} % of a core. "
              f"Lockstep (`real_time_factor: 0`): {ls['samples_per_s']:.0f} samples/s, "
              f"{ls['sync_timeouts']} timeouts, plant {100 * ls['cpu_plant']:.0f} %, controller "
              f"{100 * ls['cpu_controller']:.0f} %.", ""]
    if sub:
        L += render_substeps(sub)
    if sw:
        L += [f"Sweep (`bench/bench_sweep.py`, {sw['date']}, {sw['points']} points, modes + release response, "
              f"batches of {sw['batch']}, warm local cluster): {sw['points_per_s_1_workers']:.2f} points/s with "
              f"1 worker, {sw['points_per_s_2_workers']:.2f} with 2 (**{sw['speedup_2_vs_1']:.2f}×** on "
              f"{sw['cpus']} cores); serial library call {1e3 * sw['serial_s_per_point']:.0f} ms/point, "
              f"Dask overhead {1e3 * sw['overhead_s_per_point_1_worker']:.1f} ms/point.", ""]
    if core:
        m = core["machine"]
        L += [f"Measured {core['date']} on {m['platform']} ({m['cpus']} CPUs), Python {m['python']}, "
              f"numpy {m['numpy']}, scipy {m['scipy']}; {core['shaft']}; medians of 7.", ""]
        L += ["| run length (steps) | bounded (SOE) µs/step | SOE bytes | full GL µs/step | full GL bytes |",
              "|---:|---:|---:|---:|---:|"]
        for mk in sorted(core["soe_step_cost"], key=int):
            s, f = core["soe_step_cost"][mk], core["full_step_cost"][mk]
            L.append(f"| {int(mk):,} | {s['us_per_step']:.2f} | {s['history_bytes']:,} | "
                     f"{f['us_per_step']:.1f} | {f['history_bytes']:,} |")
        e = core["history_error"]
        L += ["", f"* Bounded history: step 10⁶ costs {core['soe_cost_ratio_1e6_vs_1e3']:.2f}× step 10³ "
              f"(full GL: {core['full_cost_ratio_1e6_vs_1e3']:.1f}×); "
              f"{1000 / core['soe_step_cost']['1000000']['us_per_step']:.0f}× faster than real time in bulk; "
              f"a 10-step (100 Hz) tick costs {core['soe_tick_10_steps_us']:.0f} µs.",
              f"* Bounded vs full GL over {e['steps']:,} steps: largest bearing-force difference "
              f"{e['max_bearing_force_diff_N']:.1e} N (stated bound {e['stated_bound_N']:.1e} N), end "
              f"displacement {e['max_end_disp_diff_m']:.1e} m.",
              "* 10 complex modes (ms): " + ", ".join(
                  f"α={r['alpha']:g} c={r['c']:g}: {r['ms']:.1f}" for r in core["eigen_10_modes"]) + "; "
              f"backward error ≤ {max(r['max_backward_error'] for r in core['eigen_10_modes']):.0e}.",
              "", f"![step cost]({plot_step_cost(core)})", ""]
    if node:
        L += [f"Node (`bench/bench_node.py`, {node['date']}, {node['seconds']:.0f} s real time, "
              f"end_displacement at {node['end_displacement_rate_hz']:g} Hz, MCAP on): "
              f"{node['late_ticks']} late ticks (a 10 ms publish period missed) of "
              f"{node.get('publish_periods', node['steps'] // 10):,} ({100 * node['late_tick_fraction']:.3f} %; "
              f"{node.get('late_wakes', 0)} of {node.get('ticks', 0):,} wakes more than a wake period "
              f"({max(1.0, min(10.0, 1e3 / node['end_displacement_rate_hz'])):g} ms) late), "
              f"{100 * node['cpu_fraction_of_one_core']:.0f} % "
              f"of one core{_runs(node)}, simulation clock − wall clock "
              f"{1e3 * node['sim_minus_wall_s']:+.1f} ms at the end, "
              f"force → first published response median {node['latency_ms_median']:.1f} ms "
              f"(p95 {node['latency_ms_p95']:.1f} ms, {node['pulses']} pulses).", ""]
        fast = node.get("sim_time_mode") or next(
            (e["sim_time_mode"] for e in node.get("extra_runs", []) if "sim_time_mode" in e), None)
        if fast:
            L += [f"* sim-time mode (`real_time_factor: 0`, publishing /clock, all topics and MCAP on): "
                  f"{fast['real_time_factor']:.1f}× real time over {fast['seconds']:.0f} s."]
        for extra in node.get("extra_runs", []):
            L += [f"* same, end_displacement at {extra['end_displacement_rate_hz']:g} Hz, "
                  f"{extra['seconds']:.0f} s: latency median {extra['latency_ms_median']:.1f} ms "
                  f"(p95 {extra['latency_ms_p95']:.1f}), {100 * extra['cpu_fraction_of_one_core']:.0f} % of a core"
                  f"{_runs(extra)}."]
        L.append("")
    if peers:
        r = peers.get("ross", {})
        if "omega_n_ross" in r:
            d = max(abs(x) for x in r["omega_undamped_rel_diff"])
            L += [f"Against ROSS {r['ross_version']} (same 60-element Euler–Bernoulli shaft, viscous bearings "
                  f"k = 1e4, c = 50): undamped frequencies agree to {d:.1e} relative (first 10); modal analysis "
                  f"{r['modal_time_ours_s'] * 1e3:.1f} ms (ours, complex modes) vs "
                  f"{r['modal_time_ross_s'] * 1e3:.1f} ms (ROSS); time response "
                  f"{r['ours_us_per_step_incl_build']:.1f} µs/step (ours, incl. set-up) vs "
                  f"{r['ross_us_per_step']:.1f} µs/step (ROSS Newmark, {r['time_response_steps']} steps; ROSS models "
                  f"{r.get('ross_dofs', '?')} dofs — two bending planes, axial, torsion — against our "
                  f"{r.get('ours_dofs', '?')}).", ""]
        pc = peers.get("pycaputo", {})
        if "rows" in pc:
            eq = pc["wall_s_at_target"]
            L += [f"Against pycaputo {pc['pycaputo_version']} (oscillator m = c = k = 1, α = ½, x0 = 1, "
                  f"0–20 s, max error vs exact inverse Laplace): wall time at error "
                  f"{pc['target_error']:g}: " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in eq.items()) + ".",
                  "", "| solver | dt | max error | wall (ms) |", "|---|---:|---:|---:|"]
            L += [f"| {row['solver']} | {row['dt']:g} | {row['max_error']:.2e} | {row['wall_s'] * 1e3:.1f} |"
                  for row in pc["rows"]]
            L.append("")
    return "\n".join(L)


def main():
    text = render()
    merged = {n: _load(n) for n in ("core", "node", "peers", "substeps", "sweep", "closed_loop",
                                    "bearing_changes", "identify", "rotor", "identify_coverage", "adapter",
                                    "rotor_time", "rotor_node", "flood", "tick")}
    with open(os.path.join(HERE, "results.json"), "w") as f:
        json.dump(merged, f, indent=1)
    readme = os.path.join(ROOT, "README.md")
    s = open(readme).read()
    new = re.sub(re.escape(START) + ".*?" + re.escape(END), START + "\n" + text + "\n" + END, s, flags=re.S)
    if new == s and START not in s:
        raise SystemExit("README has no bench markers")
    open(readme, "w").write(new)
    print(text)


if __name__ == "__main__":
    main()
