"""Mutation testing of the planner and the world with mutmut, one module at a time.

Usage (from the repository root)::

    .venv/bin/python tests/mutation.py                      # every module in MODULES
    .venv/bin/python tests/mutation.py planner/retraction.py  # one module
    .venv/bin/python tests/mutation.py --list                # the modules and their tests
    .venv/bin/python tests/mutation.py planner/connect.py --mutants 'planner.connect.x__search*'
                                                             # only the mutants matching (fnmatch)

Each module runs in its own copy of the tree under ``build/mutation/<module>/``
with its own mutmut configuration: only that module is mutated, and only its
tests are selected (mutmut then runs, for each mutant, just the selected tests
that called the mutated function, stopping at the first failure). Results stay
in that directory between runs (``cd build/mutation/<module> && mutmut results``,
``mutmut show NAME``); a run only re-tests what changed. It ends with one line
per module: killed, survived, timed out, and other outcomes.

Not part of ``make test``: a module takes minutes to an hour on two cores.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "build" / "mutation"
#: What the tests need besides the mutated packages.
COPY = ("planner", "sim", "passage", "haptics", "review", "bench", "scenes", "recordings", "tests")

#: mutmut's own default: a mutant is stopped after 2 x this x (its tests' clean time + 1 s) of CPU time.
TIMEOUT_MULTIPLIER = 15.0

#: The fast tests of the obstacles kept as their own triangles (the world's inside test).
_CONCAVE_WORLD = (
    "tests/test_world.py::test_a_concave_obstacle_keeps_its_notch_and_a_concave_part_is_measured_as_convex",
    "tests/test_world.py::test_a_concave_mesh_obstacle_agrees_with_the_boxes_of_its_l_inside_and_out",
    "tests/test_world.py::test_a_part_wholly_inside_the_l_next_to_each_face_of_its_box_reads_deep",
    "tests/test_world.py::test_an_obstacle_of_vertices_alone_is_their_hull_and_one_of_one_triangle_is_that_triangle",
    "tests/test_world.py::test_a_mesh_piece_is_asked_at_its_own_centre_not_its_frames_origin",
    "tests/test_world.py::test_a_planar_part_whose_piece_sits_high_above_its_origin_is_found_inside_a_raised_mesh",
    "tests/test_world.py::test_a_part_at_the_low_corner_of_an_l_whose_first_triangle_lies_high_reads_deep",
    "tests/test_ompl_app.py::test_a_curved_world_is_kept_as_its_own_triangles_and_agrees_with_the_analytic_torus",
)
#: Module -> the fast tests that exercise it (test files or node ids).
MODULES: dict[str, tuple[str, ...]] = {
    "planner/retraction.py": (
        "tests/test_retraction.py",
        "tests/test_3d.py::test_se3_retraction_pushes_a_tilted_part_out_of_the_plate",
    ),
    # the fast ones: the others plan the r5 recording first (a plan a test and a mutant)
    "planner/smoothing.py": tuple(
        f"tests/test_smoothing.py::{t}"
        for t in (
            "test_free_space_collapses_to_one_straight_motion",
            "test_a_two_leg_path_through_the_hole_shortcuts_to_its_corner",
            "test_a_jump_is_taken_only_within_the_limit_of_the_rough_path",
            "test_a_loop_held_beyond_the_limit_is_cut_by_a_jump_no_farther_than_its_ends",
            "test_the_deviation_of_a_turn_is_the_farthest_corner_displacement",
            "test_the_deviation_is_measured_every_step_of_part_travel",
            "test_every_corner_counts_in_the_deviation",
            "test_integer_configurations_are_measured_as_floats",
            "test_no_path_or_no_rough_path_has_no_deviation",
            "test_the_deviation_in_3d_is_the_farthest_corner_displacement",
            "test_smoothing_shortcuts_window_by_window",
            "test_vertices_beyond_the_limit_are_cut_by_a_valid_jump_within_it",
            "test_a_path_within_the_limit_or_too_short_is_not_cut",
            "test_a_peak_inside_a_run_no_jump_cuts_is_cut_from_within_the_run",
            "test_a_peak_next_to_a_runs_first_vertex_is_cut_by_the_one_jump_that_keeps_to_the_users_corner",
            "test_a_jump_over_a_vertex_within_the_limit_keeps_to_the_limit_though_its_ends_are_beyond",
            "test_a_loop_that_dips_within_the_limit_between_two_runs_is_cut_once_no_run_can_be",
            "test_a_vertex_is_drawn_part_of_the_way_to_the_user_and_turned_about_each_axis",
            "test_the_draw_keeps_the_ends_and_draws_every_far_vertex_past_a_near_one",
            "test_a_free_vertex_is_drawn_onto_the_users_own_placement_whatever_the_limit",
            "test_a_vertex_the_wall_keeps_from_the_user_at_every_turn_still_moves_part_of_the_way",
            "test_a_vertex_is_drawn_only_where_its_motions_from_and_to_its_neighbours_are_clear",
            "test_a_run_beyond_the_limit_is_not_cut_by_a_jump_through_the_wall",
        )
    )
    + tuple(
        f"tests/test_faithful.py::{t}"  # towards_user and cut_beyond, on hand-made paths
        for t in (
            "test_a_vertex_retracted_off_the_users_path_is_turned_back_onto_it",
            "test_a_shortcut_may_not_stay_as_far_as_one_far_vertex_all_along",
        )
    ),
    "planner/seeds.py": (
        "tests/test_seeds.py",
        "tests/test_pipeline.py::test_seeds_are_denser_in_contact_and_keep_start_and_goal",
        "tests/test_retraction.py::test_seeds_with_clearance_join_straight_more_often",
    ),
    "sim/world.py": ("tests/test_world.py", "tests/test_space.py", _CONCAVE_WORLD[-1]),
    "planner/budget.py": (
        "tests/test_connect.py",
        "tests/test_retraction.py::test_a_descent_ends_at_its_budgets_check_count",
        "tests/test_seeds.py::test_seeding_ends_at_its_budgets_check_count",
    ),
    "planner/connect.py": (
        "tests/test_connect.py",
        "tests/test_smoothing.py::test_nearest_pair_of_two_large_trees_is_the_brute_force_one",
        # pull_towards on hand-made paths (test_connect.py reaches it only through one wide-tube search)
        "tests/test_faithful.py::test_a_detour_found_in_a_wide_tube_is_pulled_back_where_the_way_allows",
    ),
    # the plans of the r9 recording (under a second each), not those of r5 and r2.2 (10-30 s each)
    "planner/pipeline.py": (
        *(
            f"tests/test_pipeline.py::{t}"
            for t in (
                "test_a_plan_runs_from_the_start_to_the_goal_through_seeds_joined_in_order",
                "test_a_plan_counts_every_check_it_made",
                "test_a_plan_from_a_given_start_begins_there",
                "test_a_recording_is_planned_in_a_world_of_its_own_scene",
                "test_a_plan_out_of_time_fails_at_its_first_segment_with_no_path",
                "test_a_take_of_one_sample_is_planned_from_the_start_to_the_goal",
                "test_a_plan_without_a_check_budget_or_the_certificate_is_never_a_success",
                "test_seeds_that_could_not_be_retracted_are_dropped_and_named",
                "test_a_pair_not_joined_at_once_is_reseeded_from_the_samples_between",
                "test_a_hard_pair_is_searched_again_with_doubled_budgets_until_its_own_budget_is_spent",
                "test_a_plans_check_budget_ends_its_searches_before_its_segments_budget",
                "test_a_plans_check_budget_ends_its_retractions",
                "test_a_takes_first_seeding_ends_at_its_check_budget_and_the_plan_goes_on",
                "test_a_plans_searches_do_not_depend_on_what_ran_before_it_in_the_process",
                "test_a_seed_pushed_out_on_the_far_side_is_retracted_again_on_its_neighbours_side",
                "test_a_seeds_retraction_on_its_neighbours_side_ends_at_the_segments_check_budget",
                "test_seeds_held_at_the_users_progress_do_not_walk_down_a_wall_the_user_could_not_pass",
                "test_a_path_the_second_engine_rejects_is_no_success_and_says_why",
                "test_the_smoothing_is_limited_by_the_takes_depth_or_the_given_limit",
                "test_a_smoothed_path_that_fails_the_dense_check_is_not_used",
                "test_a_path_that_stops_short_of_the_goal_is_no_success",
                "test_bad_pipeline_parameters_are_parameter_errors",
                "test_the_smallest_pipeline_parameters_are_accepted_and_an_empty_take_is_not",
            )
        ),
        "tests/test_endpoints.py::test_a_take_that_stops_at_the_wall_is_no_success_and_says_how_far_it_ended",
    ),
    # not the zslot capture (7 s): whether its take touches the plate depends on how far the simplifier gets
    # in its time limit, and mutmut's instrumented code is slower
    "planner/virtual_user.py": tuple(
        f"tests/test_virtual_user.py::{t}"
        for t in (
            "test_erode_convex_moves_every_face_inwards_by_the_depth",
            "test_params_throw_error_if_margins_are_not_ascending_fractions",
            "test_a_file_scene_is_loosened_by_eroding_the_part_within_the_penetration_budget",
            "test_the_corridor_bounds_the_position_to_the_start_goal_box_padded_within_the_scene",
            "test_a_hole_scene_is_loosened_by_widening_the_hole_half_a_margin_more_each_level",
            "test_the_user_tries_the_first_widening_with_half_the_time_and_a_file_scene_the_small_margins_briefly",
            "test_a_capture_moves_like_a_hand_from_the_start_to_the_goal_and_measures_the_real_scene",
            "test_no_way_within_the_time_is_a_no_rough_path_error",
            "test_bad_virtual_user_parameters_are_parameter_errors",
            "test_the_smallest_virtual_user_parameters_are_accepted",
            "test_a_box_part_is_eroded_in_the_plane_for_se2_and_in_every_axis_for_se3",
            "test_the_user_tries_the_flat_slice_first_then_quarter_turns_each_holding_the_part_at_the_start",
            "test_the_hands_drift_is_slow_and_within_the_amplitude",
            "test_the_hands_drift_off_a_straight_way_is_capped_by_the_scenes_budget_and_tapered_at_the_ends",
            # a given way (no planner) in SE(2) and SE(3), the loosening ladder, the SE(3) searches stood in for
            "test_a_slow_hand_along_a_known_way_drifts_slowly_capped_and_tapered_and_the_same_for_its_seed",
            "test_a_user_stuck_in_a_widened_hole_widens_it_again_and_plans_with_its_seed",
            "test_an_se3_user_tries_the_flat_slice_then_each_quarter_turn_briefly_then_six_dimensions",
            "test_an_se3_scene_files_user_heads_straight_for_the_goal_after_the_flat_slice",
            # the capture's purse of checks: its arithmetic, what a search is given and pays, and two hopeless
            # captures counted by their worlds (under a second each)
            "test_a_purse_shares_its_piece_checks_out_as_whole_checks_of_the_part",
            "test_a_users_search_is_bounded_by_checks_alone_and_pays_the_purse_what_its_world_counted",
            "test_all_the_searches_of_a_hopeless_capture_spend_at_most_the_plan_timeout_in_checks",
            "test_a_part_of_more_pieces_gets_as_many_fewer_checks_from_the_same_purse",
            # the capture's seed restarts OMPL's stream (three r7 captures, about 2 s)
            "test_a_capture_does_not_depend_on_what_ran_before_it_in_the_process",
        )
    ),
    # the plans of r8 and r2.2 (a few seconds each) besides the unit tests: the pipeline anchors every take
    "planner/endpoints.py": (
        "tests/test_endpoints.py",
        "tests/test_replan.py::test_anchor_snaps_near_ends_and_adds_far_ones",
    ),
    # the record and the search's parts on hand-made takes, probes planning r9; not the deficit search at r2.2
    # (tests/test_faithful.py, a minute of planning a mutant)
    "planner/failure.py": (
        "tests/test_failure.py",
        "tests/test_faithful.py::test_the_deficit_search_is_not_stopped_by_a_failure_far_below_a_success",
        "tests/test_faithful.py::test_the_deficit_search_stops_when_its_checks_are_spent_whatever_the_clock",
        "tests/test_pipeline.py::test_a_plan_out_of_time_fails_at_its_first_segment_with_no_path",
        "tests/test_endpoints.py::test_a_take_that_stops_at_the_wall_is_no_success_and_says_how_far_it_ended",
    ),
    "planner/certificate.py": (
        "tests/test_certificate.py",
        "tests/test_pipeline.py::test_a_path_the_second_engine_rejects_is_no_success_and_says_why",
    ),
    "sim/coal_scene.py": (
        "tests/test_certificate.py",
        "tests/test_endpoint_shift.py",
    ),
    "planner/ompl_setup.py": (
        "tests/test_ompl_setup.py",
        "tests/test_connect.py",
        "tests/test_baseline.py::test_baseline_in_process_counts_checks_and_nodes",
        "tests/test_baseline.py::test_baseline_names_its_method_after_the_planner",
        "tests/test_baseline.py::test_baseline_throws_error_if_timeout_is_not_positive",
    ),
    # the concave-mesh obstacles, against the L's two boxes, a hollow cube and the analytic torus
    "sim/inside.py": (
        "tests/test_inside.py",
        *_CONCAVE_WORLD,
    ),
    # run with --mutants 'sim.shapes.x_concave_mesh*': the rest of the module is the builders' own
    "sim/shapes.py": (
        *_CONCAVE_WORLD,
        "tests/test_window.py::test_a_concave_mesh_obstacle_is_drawn_as_its_triangles_not_its_hull",
        "tests/test_scene_file.py::test_concave_obstacle_mesh_is_decomposed_and_penetrable",
    ),
    # run with --mutants 'sim.mesh.x_is_convex*'; and sim/decompose.py with 'sim.decompose.x_decompose*':
    # analytic shapes judged in seconds, not the slicer's minute-long cuts (a mutant that sends a mesh there
    # would time out rather than be judged)
    "sim/mesh.py": ("tests/test_convexity.py",),
    "sim/decompose.py": ("tests/test_convexity.py",),
    # in process only: mutmut maps a mutant to the tests that called its function in the same process
    "planner/baseline.py": tuple(
        f"tests/test_baseline.py::{t}"
        for t in (
            "test_baseline_in_process_counts_checks_and_nodes",
            "test_baseline_report_is_the_scenes_plan_certified_and_timed_in_parts",
            "test_baseline_without_a_way_through_fails_with_an_empty_unverified_path",
            "test_baseline_names_its_method_after_the_planner",
            "test_baseline_path_the_second_engine_rejects_is_no_success_and_names_the_wall",
            "test_baseline_path_that_fails_the_dense_check_is_no_success",
            "test_baseline_throws_error_if_timeout_is_not_positive",
        )
    ),
}


def _config(module: str, tests: tuple[str, ...], timeout_multiplier: float = TIMEOUT_MULTIPLIER) -> str:
    """The ``[tool.mutmut]`` table for one module (see ``--timeout-multiplier``)."""
    quoted = ", ".join(f'"{t}"' for t in tests)
    return (
        "[tool.mutmut]\n"
        f"timeout_multiplier = {timeout_multiplier!r}\n"
        'source_paths = ["planner", "sim"]\n'
        f'only_mutate = ["{module}"]\n'
        'also_copy = ["passage", "haptics", "review", "bench", "scenes", "recordings"]\n'
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
        f"pytest_add_cli_args_test_selection = [{quoted}]\n"
    )


def prepare(module: str, timeout_multiplier: float = TIMEOUT_MULTIPLIER) -> Path:
    """Copy the tree into the module's directory (keeping times, so unchanged files are not re-tested)."""
    work = WORK / module.replace("/", "_").removesuffix(".py")
    work.mkdir(parents=True, exist_ok=True)
    for name in COPY:
        if (ROOT / name).exists():
            shutil.copytree(
                ROOT / name,
                work / name,
                dirs_exist_ok=True,
                ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis"),
            )
    pyproject = (ROOT / "pyproject.toml").read_text()
    (work / "pyproject.toml").write_text(pyproject + "\n" + _config(module, MODULES[module], timeout_multiplier))
    return work


def counts(work: Path, mutmut: str) -> collections.Counter[str]:
    """Outcome counts of the module's mutants, from ``mutmut results --all true``."""
    out = subprocess.run([mutmut, "results", "--all", "true"], cwd=work, capture_output=True, text=True).stdout
    return collections.Counter(m.group(1) for m in re.finditer(r":\s*([a-z ]+)$", out, re.MULTILINE))


def main() -> int:
    """Run mutmut over the chosen modules; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", help="default: all of " + ", ".join(MODULES))
    ap.add_argument("--list", action="store_true", help="print the modules and their tests")
    ap.add_argument("--max-children", type=int, default=max(1, (os.cpu_count() or 2) - 1))
    ap.add_argument(
        "--mutants",
        nargs="+",
        default=[],
        metavar="NAME",
        help="run only these mutants (names or fnmatch patterns, as `mutmut results` prints them)",
    )
    ap.add_argument(
        "--timeout-multiplier",
        type=float,
        default=TIMEOUT_MULTIPLIER,
        help="a mutant is stopped after 2 x this x (its tests' clean time + 1 s) of CPU time (mutmut's "
        "default 15); a changed value re-runs the mutants that timed out",
    )
    args = ap.parse_args()
    if args.list:
        for m, tests in MODULES.items():
            print(m, " ".join(tests))
        return 0
    bad = [m for m in args.modules if m not in MODULES]
    if bad:
        print(f"no tests chosen for {bad[0]}; choose from {', '.join(MODULES)}", file=sys.stderr)
        return 2
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    env = {**os.environ, "RERUN_ANALYTICS": "off", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    summary = []
    for module in args.modules or list(MODULES):
        work = prepare(module, args.timeout_multiplier)
        run = [mutmut, "run", "--max-children", str(args.max_children), *args.mutants]
        subprocess.run(run, cwd=work, env=env, check=False)
        c = counts(work, mutmut)
        summary.append(
            f"{module}: {c['killed']} killed, {c['survived']} survived, {c['timeout']} timed out, "
            f"{sum(c.values()) - c['killed'] - c['survived'] - c['timeout']} other ({dict(c)})"
        )
    print("\n".join(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
