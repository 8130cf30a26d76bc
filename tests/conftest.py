import os
import shutil
import tempfile

import jax
import pytest
from hypothesis import settings

import schuler_jax

# Compilation dominates the suite's time (XLA, about three quarters of its CPU
# time). One persistent compilation cache for the whole session, shared by the
# xdist workers, the notebook kernels and the programs the tests start (they
# inherit the environment), and XLA's faster-compiling CPU emitters
# (`schuler_jax.configure_compilation`). The folder is new for each session,
# so no test depends on an earlier run; name one in SCHULER_JAX_CACHE to keep
# it between runs. The controller sets both in the environment before the
# workers start, and removes the folder it made at the end.
_MADE_CACHE = None
if "SCHULER_JAX_CACHE" not in os.environ:
    _MADE_CACHE = tempfile.mkdtemp(prefix="schuler-jax-test-cache-")
    os.environ["SCHULER_JAX_CACHE"] = _MADE_CACHE
schuler_jax.configure_compilation()

# Physics in float64 (see README: float64 policy); strict promotion so that a
# silent int->float or float32->float64 promotion fails loudly, as in diffrax.
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# JIT compilation dominates; keep property tests small and free of deadlines.
settings.register_profile("ci", max_examples=25, deadline=None, print_blob=True)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def earth():
    import schuler_jax

    return schuler_jax.Earth()


# The heaviest validation runs, kept out of the default run so that CI stays
# within its 15 minutes on 2 cores; `python -m pytest -m slow` runs them.
# Each is 30-100 s of compilation and solving on 2 cores.
SLOW = {
    "test_faults.py::test_sigkill_at_random_moments_then_resume_is_bit_identical",
    "test_faults.py::test_ctrl_c_says_where_to_resume_and_resumes",
    "test_linear_fast.py::test_default_agrees_with_closed_form_through_a_sharp_turn",
    "test_linear_fast.py::test_gradient_through_the_fast_path_at_constant_steps",
    "test_linear_fast.py::test_default_keeps_the_torques",
    "test_linear_fast.py::"
    "test_defaults_run_the_documented_ship_hour_in_steps_set_by_the_motion",
    "test_exact_objective.py::test_batch_in_chunks_equals_vmap",
    "test_time_objectives_torques.py::"
    "test_zero_torques_an_unused_measurement_error_changes_nothing",
    "test_breakpoints.py::test_fast_gyro_on_kinks_converges_monotonically",
    "test_instruments_forms.py::"
    "test_sphere_and_angular_momentum_forms_agree_with_all_torques",
    "test_robust.py::test_one_and_eight_devices_give_the_same_numbers",
    "test_robust.py::test_tolerance_budget_checked_by_direct_sampling",
    "test_notebooks.py::test_notebook_runs[03_nonlinear_vs_linear]",
    "test_notebooks.py::test_notebook_runs[09_voyage_replay]",
    "test_notebooks.py::test_notebook_runs[02_linear_response_ship]",
    "test_notebooks.py::test_notebook_runs[04_design_optimisation]",
    "test_time_objectives_torques.py::"
    "test_nonlinear_objective_with_the_torques_agrees_with_the_linear",
    "test_time_objectives_torques.py::"
    "test_gradients_wrt_damping_erection_and_correction",
    "test_robust.py::test_robust_gradient_matches_finite_differences[quantile]",
    "test_nonlinear.py::test_gradient_of_deviation_metric_matches_finite_differences",
    "test_linear.py::test_random_realisation_rms_matches_frequency_domain_variance",
    "test_linear.py::test_out_of_range_warns_and_max_steps_fails",
    "test_exact_objective.py::"
    "test_gradient_wrt_the_spectrum_matches_finite_differences[roll.peak_period]",
    "test_exact_objective.py::"
    "test_gradient_wrt_the_spectrum_matches_finite_differences[manoeuvre.width]",
    "test_harmonic.py::test_gradients_through_the_lines_match_finite_differences",
    "test_harmonic.py::test_fast_gyro_with_two_lines_converges_monotonically",
    "test_nonlinear.py::test_tuned_body_pendulum_follows_the_vertical_exactly",
    # With FastGyro as simulate_linear's default (its compile is longer than
    # Tsit5's): a second gradient check and two limits that CI covers once.
    "test_time_objectives.py::test_linear_gradient_matches_central_differences",
    "test_compare.py::test_small_amplitude_limit_residual_is_third_order",
    # Two compilations of simulate_linear for an hour at rest (about 50 s);
    # test_plumb_and_model_references_at_rest checks the same acceleration
    # to 1e-12 m/s^2 in the default run.
    "test_logs_imu.py::test_levelled_imu_at_rest_for_an_hour_is_the_models_answer",
    # The PX4 flight with its accelerometer end to end (about 40 s of
    # compilation for its own length bucket).
    "test_replay.py::test_program_replays_the_flight_with_its_accelerometer",
    "test_time_objectives_torques.py::"
    "test_the_constant_step_objective_is_the_adaptive_one",
    # Issue 26 (the error sources of real instruments): (8) against (17) and
    # the time objectives, each with a cheaper sibling in the default run.
    "test_case_damping.py::"
    "test_case_damping_in_8_agrees_with_17_in_the_small_angle_limit",
    "test_case_damping.py::test_compare_models_carries_the_built_instrument",
    "test_drift.py::test_a_time_scenario_with_a_drift_measures_its_response",
    "test_erection_built.py::test_turn_error_in_8_agrees_with_17",
    "test_erection_built.py::test_lag_and_square_limit_in_8_agree_with_17",
    "test_erection_built.py::test_gradients_through_the_cutoff_and_the_lag",
    "test_erection_built.py::test_designs_with_a_lag_batch_under_vmap",
}


# Files whose tests are heaviest (seconds on 2 cores, measured), run first so
# that the last tests to finish are short ones; notebooks first of all.
HEAVY_FIRST = (
    "test_notebooks.py",
    "test_exact_objective.py",
    "test_faults.py",
    "test_linear.py",
    "test_time_objectives.py",
    "test_harmonic.py",
    "test_replay.py",
    "test_compare.py",
    "test_time_objectives_torques.py",
    "test_nonlinear.py",
    "test_velocity_error.py",
    "test_objectives.py",
    "test_robust.py",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.nodeid.split("/")[-1]
        if name in SLOW:
            item.add_marker(pytest.mark.slow)
        # One xdist group per file, so that the tests of a file share their
        # compilations in one process (`--dist loadgroup`); each notebook is
        # a group of its own, since notebooks share nothing in-process.
        file = name.split("::")[0]
        group = name if file == "test_notebooks.py" else file
        item.add_marker(pytest.mark.xdist_group(group))

    def rank(item):
        file = item.nodeid.split("/")[-1].split("::")[0]
        return HEAVY_FIRST.index(file) if file in HEAVY_FIRST else len(HEAVY_FIRST)

    items.sort(key=rank)  # stable: the order within a file is kept


def pytest_unconfigure(config):
    if _MADE_CACHE is not None and not os.environ.get("PYTEST_XDIST_WORKER"):
        shutil.rmtree(_MADE_CACHE, ignore_errors=True)
