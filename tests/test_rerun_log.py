"""wmr_mj.outputs.recording (writer, blueprint, reader): the .rrd read back holds both plants, the blueprint, the exact series and the terrain;
writes are atomic."""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from controllers.basis import paper_basis
from wmr_mj.outputs import atomic
from wmr_mj.outputs.recording import blueprint, writer
from wmr_mj.params import RobotParams
from wmr_mj.resources import model_path
from wmr_mj.outputs.recording.reader import read_all_series, read_series
from wmr_mj.outputs.recording.writer import write_recording
from wmr_mj.run import metrics
from wmr_mj.run.record import Chunk
from wmr_mj.run.result import COMPLETED, DIVERGED, INTERRUPTED, Result
from wmr_mj.plants.terrain import FrictionPatch, Slope, Terrain

DT = 1e-3
DURATION = 2.0


def make_result(plant, seed, status=COMPLETED, cause="", duration=DURATION, normal_force=True):
    """A seeded random run in the shape the runner produces (N rows; NaN normal force when not modelled)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / DT)) + 1
    t = np.arange(n) * DT
    states = np.column_stack((
        t + 0.05 * rng.standard_normal(n), np.sin(0.5 * t) + 0.5 * t + 1, rng.uniform(-np.pi, np.pi, n),
        np.cumsum(rng.standard_normal(n)) * 0.01, np.cumsum(rng.standard_normal(n)) * 0.01,
        rng.standard_normal(n), rng.standard_normal(n),
    ))
    reference = np.column_stack((t, np.sin(0.5 * t) + 0.5 * t + 1, np.ones(n), 0.25 * np.cos(0.5 * t) + 0.5))

    def pair():
        return rng.standard_normal((n, 2))

    return Result(
        plant=plant, controller="irl_do", dt=DT, control_period=1, tracking_offset=0.2, torque_limit=10.0, time=t,
        states=states,
        inputs=pair(), commanded=pair(), velocity=rng.standard_normal((n, 3)), reference=reference,
        reference_acceleration=pair(), slip_longitudinal=pair(), slip_lateral=rng.standard_normal(n),
        normal_force=pair() + 44.0 if normal_force else np.full((n, 2), np.nan),
        wheel_contact=(rng.random((n, 2)) > 0.1).astype(float), disturbance=pair(),
        tilt=0.01 * pair() if normal_force else np.full((n, 2), np.nan),
        lift=rng.integers(0, 3, (n, 2)).astype(float) if normal_force else np.full((n, 2), np.nan),
        signals={"zeta": rng.standard_normal((n, 4)), "e_p": pair(), "critic_weights": rng.standard_normal((n, 9)),
                 "actor_weights": rng.standard_normal((n, 9)), "d_hat": pair(), "d_true": pair(),
                 "kappa_det": rng.standard_normal((n, 1)), "novelty": rng.standard_normal((n, 3)), "probe": pair()},
        status=status, cause=cause, end_time=float(t[-1]),
    )


class Recording:
    """One .rrd read back: its temporal columns (``read_series``), static components, the blueprint."""

    def __init__(self, path):
        self.path = path
        reader = RrdReader(path)
        self.chunks = reader.stream().to_chunks()
        self.blueprints = reader.blueprints()
        self.blueprint_chunks = [c.to_record_batch() for c in reader.stream(store=self.blueprints[0]).to_chunks()]

    @property
    def entities(self):
        return {c.entity_path for c in self.chunks}

    def column(self, entity, component):
        return read_series(self.path, entity, component)

    def static(self, entity, component):
        """The last static value of a component (a list: one entry per instance)."""
        for chunk in self.chunks:
            batch = chunk.to_record_batch()
            if chunk.entity_path == entity and chunk.is_static and component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
        raise AssertionError(f"{entity} has no static {component}")

    def blueprint_values(self, component):
        return [v for b in self.blueprint_chunks if component in b.schema.names for v in b.column(component).to_pylist()]

    def views(self):
        """Every view of the blueprint by name: its class, contents, legend (visible, corner) and y range."""
        reader = RrdReader(self.path)
        parts: dict[str, dict] = {}
        for chunk in reader.stream(store=self.blueprints[0]).to_chunks():
            path = chunk.entity_path
            if not path.startswith("/view/"):
                continue
            batch = chunk.to_record_batch()
            view = parts.setdefault(path.split("/")[2], {})
            for name in batch.schema.names:
                if ":" in name:
                    view[name] = batch.column(name).to_pylist()[-1]
        return {v["ViewBlueprint:display_name"][0]: v for v in parts.values() if "ViewBlueprint:display_name" in v}


@pytest.fixture(scope="module")
def two_plants():
    return [make_result("mujoco", seed=1), make_result("analytic", seed=2, status=DIVERGED, cause="singular",
                                                      duration=1.5, normal_force=False)]


@pytest.fixture(scope="module")
def recording(two_plants, tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    assert write_recording(path, two_plants) == path
    return Recording(path)


def test_each_plant_has_its_own_subtree(recording):
    for plant in ("mujoco", "analytic"):
        for entity in ("robot", "robot/wheel_left/spin", "reference/target", "top_view/m", "top_view/path_p",
                       "tracking/position_error", "torques/applied", "torques/commanded", "signals/critic_weights",
                       "signals/d_hat", "slip/longitudinal", "slip/lateral", "contact/wheel_contact"):
            assert f"/{plant}/{entity}" in recording.entities
    roots = {e.split("/")[1] for e in recording.entities if e.count("/") >= 2}
    assert roots == {"mujoco", "analytic"}


def test_blueprint_is_embedded_with_the_dashboard(recording):
    assert [b.application_id for b in recording.blueprints] == ["wmr-mj"]
    # A plot names its unit right after its name, then what else it says: "critic weights W1 [cost units]; shades ...".
    names = {n for names in recording.blueprint_values("ViewBlueprint:display_name") for n in names}
    for expected in ("robots 3D", "top view (x right, y up)", "position error, whole run [m]",
                     "position error [m] over [0.75, 2] s", "zeta [m; m/s]", "wheel torque [N m]",
                     "critic weights W1 [cost units]", "actor weights W2 [cost units]", "d_hat vs d [m/s^2]",
                     "longitudinal slip [m/s]", "normal force [N]", "probing signal [N m]", "status"):
        assert any(name.startswith(expected) for name in names), expected
    tabs = {n for names in recording.blueprint_values("ContainerBlueprint:display_name") for n in names}
    assert {"tracking", "torques", "learning", "observer", "slip & contact", "controller"} <= tabs
    queries = [tuple(q) for q in recording.blueprint_values("ViewContents:query")]
    assert ("/mujoco/tracking/position_error", "/analytic/tracking/position_error") in queries
    assert ("/", "/mujoco/robot/**", "/analytic/robot/**", "/mujoco/reference/**", "/analytic/reference/**") in queries
    assert ("/mujoco/top_view/**", "/analytic/top_view/**") in queries
    assert ("/mujoco/signals/d_hat", "/mujoco/signals/d_true", "/analytic/signals/d_hat", "/analytic/signals/d_true") in queries


@pytest.mark.parametrize("index", [0, 1])
def test_logged_position_error_gives_the_results_metrics(recording, two_plants, index):
    result = two_plants[index]
    times, error = recording.column(f"/{result.plant}/tracking/position_error", "Scalars:scalars")
    assert len(times) == len(result.time)
    np.testing.assert_allclose(times, result.time, atol=1e-9)
    np.testing.assert_array_equal(error[:, 0], result.position_error)
    after = times >= 0.5
    rms_log = np.sqrt(np.mean(error[after, 0] ** 2))
    rms_result = np.sqrt(np.mean(result.position_error[result.time >= 0.5] ** 2))
    assert rms_log == rms_result


def test_every_signal_component_is_a_named_series(recording, two_plants):
    result = two_plants[0]
    for name, values in result.signals.items():
        _, logged = recording.column(f"/mujoco/signals/{name}", "Scalars:scalars")
        np.testing.assert_array_equal(logged, values)
    names = recording.static("/mujoco/signals/critic_weights", "SeriesLines:names")
    # Components are named from the paper's basis and the error coordinates; others are numbered.
    assert names == [f"mujoco critic_weights {term}" for term in paper_basis().labels]
    assert recording.static("/mujoco/signals/zeta", "SeriesLines:names")[2] == "mujoco zeta z2a = e1' + lam e1"
    assert recording.static("/mujoco/signals/kappa_det", "SeriesLines:names") == ["mujoco kappa_det"]
    assert recording.static("/mujoco/signals/novelty", "SeriesLines:names") == [f"mujoco novelty[{i}]" for i in range(3)]
    # A signal the dashboard does not know gets its own plot in the "controller" tab.
    assert ("/mujoco/signals/novelty", "/analytic/signals/novelty") in [tuple(q) for q in recording.blueprint_values("ViewContents:query")]


def test_torques_slip_and_contact_are_logged_at_full_rate(recording, two_plants):
    result = two_plants[0]
    for entity, expected in (("torques/applied", result.inputs), ("torques/commanded", result.commanded),
                             ("torques/disturbance", result.disturbance), ("slip/longitudinal", result.slip_longitudinal),
                             ("slip/lateral", result.slip_lateral[:, None]), ("contact/normal_force", result.normal_force),
                             ("contact/wheel_contact", result.wheel_contact), ("contact/lift", result.lift),
                             ("contact/tilt", result.tilt)):
        _, logged = recording.column(f"/mujoco/{entity}", "Scalars:scalars")
        np.testing.assert_array_equal(logged, expected)


def test_series_a_plant_does_not_model_are_left_out(recording):
    assert "/mujoco/contact/normal_force" in recording.entities
    assert "/analytic/contact/normal_force" not in recording.entities
    # the chassis' tilt and the wheels' lift classes: the MuJoCo plant's only (the fixture's planar twin)
    assert "/mujoco/contact/tilt" in recording.entities and "/mujoco/contact/lift" in recording.entities
    assert "/analytic/contact/tilt" not in recording.entities


def test_robot_pose_is_decimated_and_keeps_the_last_sample(recording, two_plants):
    result = two_plants[1]  # 1.5 s at 1 ms, 100 Hz: rows 0, 10, ..., 1500
    times, translation = recording.column("/analytic/robot", "Transform3D:translation")
    expected_rows = np.arange(0, len(result.time), 10)
    assert expected_rows[-1] == len(result.time) - 1
    np.testing.assert_allclose(times, result.time[expected_rows], atol=1e-9)
    np.testing.assert_allclose(translation[:, :2], result.states[expected_rows, :2], atol=1e-5)
    np.testing.assert_allclose(translation[:, 2], RobotParams().wheel_radius, rtol=1e-6)
    _, quaternion = recording.column("/analytic/robot", "Transform3D:quaternion")
    yaw = 2 * np.arctan2(quaternion[:, 2], quaternion[:, 3])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - result.states[expected_rows, 2]))), 0, atol=1e-5)
    _, spin = recording.column("/analytic/robot/wheel_left/spin", "Transform3D:quaternion")
    np.testing.assert_allclose(2 * np.arctan2(spin[:, 1], spin[:, 3]),
                               np.angle(np.exp(1j * result.states[expected_rows, 4])), atol=1e-5)


def test_a_non_finite_last_row_is_not_drawn_but_kept_in_the_series(tmp_path):
    result = make_result("mujoco", seed=5, status=DIVERGED, cause="non_finite", duration=0.1)
    result.states[-1, :] = np.nan
    recording = Recording(write_recording(tmp_path / "nan.rrd", [result]))
    times, translation = recording.column("/mujoco/robot", "Transform3D:translation")
    np.testing.assert_allclose(times, result.time[[0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 99]], atol=1e-9)
    assert np.isfinite(translation).all()
    _, error = recording.column("/mujoco/tracking/position_error", "Scalars:scalars")
    assert len(error) == len(result.time) and np.isnan(error[-1, 0]) and np.isfinite(error[:-1]).all()


def test_pose_rate_sets_the_decimation(tmp_path, two_plants):
    path = write_recording(tmp_path / "slow.rrd", two_plants[:1], pose_rate=20.0)
    times, _ = Recording(path).column("/mujoco/robot", "Transform3D:translation")
    np.testing.assert_allclose(times, np.arange(0, 2001, 50) * DT, atol=1e-9)


def test_series_stride_keeps_every_kth_and_the_last_row(tmp_path):
    result = make_result("mujoco", seed=3, duration=0.2055)
    path = write_recording(tmp_path / "strided.rrd", [result], series_stride=10)
    times, error = Recording(path).column("/mujoco/tracking/position_error", "Scalars:scalars")
    rows = np.append(np.arange(0, len(result.time), 10), len(result.time) - 1)
    np.testing.assert_allclose(times, result.time[rows], atol=1e-9)
    np.testing.assert_array_equal(error[:, 0], result.position_error[rows])


def test_drawing_uses_the_robot_params(tmp_path, two_plants):
    params = RobotParams(half_track=0.45, wheel_radius=0.2, com_offset=0.1)
    recording = Recording(write_recording(tmp_path / "wide.rrd", two_plants[:1], params=params))
    np.testing.assert_allclose(recording.static("/mujoco/robot/wheel_right", "Transform3D:translation"), [[0, -0.45, 0]])
    np.testing.assert_allclose(recording.static("/mujoco/robot/wheel_left", "Transform3D:translation"), [[0, 0.45, 0]])
    assert recording.static("/mujoco/robot/wheel_left/spin", "Cylinders3D:radii") == pytest.approx([0.2])
    markers = recording.static("/mujoco/robot/markers", "Points3D:positions")
    np.testing.assert_allclose(markers, [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], atol=1e-7)


def test_visual_shape_matches_the_model_file():
    geoms = {g.get("name"): g for g in ET.parse(model_path("wmr.xml")).iter("geom")}

    def floats(name, attribute):
        return [float(v) for v in geoms[name].get(attribute).split()]

    assert floats("chassis_visual", "size") == pytest.approx(writer.CHASSIS_HALF_SIZE)
    assert floats("chassis_visual", "pos") == pytest.approx(writer.CHASSIS_CENTRE)
    assert floats("caster_visual", "size") == pytest.approx([writer.CASTER_RADIUS])
    assert floats("caster_visual", "pos")[0] == pytest.approx(writer.CASTER_X)
    wheel_class = next(d for d in ET.parse(model_path("wmr.xml")).iter("default") if d.get("class") == "wheel_visual")
    assert float(wheel_class.find("geom").get("size").split()[1]) == pytest.approx(writer.WHEEL_HALF_WIDTH)


def test_every_time_series_view_says_its_unit_and_names_its_lines(recording):
    """What a still image must show: the unit in every plot's name (signals of unknown unit aside), and
    a legend wherever a plot has few enough lines to name (the 9 weights per plant name their shades)."""
    from wmr_mj.outputs.units import SIGNAL_UNITS

    views = {name: view for name, view in recording.views().items()
             if view["ViewBlueprint:class_identifier"] == ["TimeSeries"]}
    assert len(views) >= 15
    for name, view in views.items():
        entities = [query.split("/", 2)[2] for query in view["ViewContents:query"]]
        if all(entity in SIGNAL_UNITS for entity in entities):
            assert re.search(r"\[(m|m/s|m/s\^2|N m|N|m\^2|rad|rad/s|cost units|1 = touching|steps)(; [^\]]+)?\]"
                             r"($|,|;| \(| over )", name), name
        legend = view.get("PlotLegend:visible", [None])[0]
        if "hover for names" in name:
            assert legend is False, name
        else:
            assert legend is True, name  # every line named in the plot
    assert any(n.startswith("zeta [m; m/s]") for n in views)
    assert any(n.startswith("d_hat vs d") and n.endswith("[m/s^2]") for n in views)


def test_the_contact_plot_leaves_out_a_plant_that_does_not_model_contact(recording):
    (contact,) = [view for name, view in recording.views().items() if name.startswith("wheel contact")]
    assert contact["ViewContents:query"] == ["/mujoco/contact/wheel_contact"]  # the analytic fixture has no normal force


def test_the_tracked_point_is_drawn_in_a_shade_of_each_plants_colour(recording):
    shades = set()
    for plant in ("mujoco", "analytic"):
        colour = blueprint.plant_colour(plant)
        expected = tuple(int(c) for c in blueprint.component_shades(colour, 3)[2])
        packed = recording.static(f"/{plant}/top_view/p", "Points2D:colors")[0]
        shade = tuple((packed >> shift) & 0xFF for shift in (24, 16, 8))
        assert shade == expected and shade != tuple(colour)
        shades.add(shade)
    assert len(shades) == 2


def test_top_view_labels_leave_the_top_left_corner_to_one_label(recording):
    labels = recording.static("/mujoco/top_view/axes/ticks", "Points2D:labels")
    positions = recording.static("/mujoco/top_view/axes/ticks", "Points2D:positions")
    top = max(y for (x, y), label in zip(positions, labels) if label.startswith("x "))
    left = min(x for (x, y), label in zip(positions, labels) if label.startswith("y "))
    # no y label in the row of the x labels, so "x -3" and "y 3" cannot meet in the corner
    assert all(y < top - 1e-9 for (x, y), label in zip(positions, labels) if label.startswith("y "))
    assert left < top  # (positions read back)


def test_a_diverged_run_gets_its_status_text_at_the_end_time(recording, two_plants):
    (batch,) = [c.to_record_batch() for c in recording.chunks if c.entity_path == "/analytic/status"]
    assert batch.column(blueprint.TIMELINE).cast("int64").to_numpy() * 1e-9 == pytest.approx([two_plants[1].end_time], abs=1e-9)
    assert batch.column("TextLog:text").to_pylist() == [["analytic: diverged at 1.500 s (singular)"]]
    assert batch.column("TextLog:level").to_pylist() == [["ERROR"]]
    # a completed run says so (the status panel is never an empty table)
    (batch,) = [c.to_record_batch() for c in recording.chunks if c.entity_path == "/mujoco/status"]
    assert batch.column("TextLog:text").to_pylist() == [["mujoco: completed at 2.000 s"]]
    assert batch.column("TextLog:level").to_pylist() == [["INFO"]]


def test_an_interrupted_run_gets_a_warning(tmp_path):
    result = make_result("mujoco", seed=6, status=INTERRUPTED, cause="interrupted", duration=0.05)
    recording = Recording(write_recording(tmp_path / "stopped.rrd", [result]))
    (batch,) = [c.to_record_batch() for c in recording.chunks if c.entity_path == "/mujoco/status"]
    assert batch.column("TextLog:level").to_pylist() == [["WARN"]]
    assert batch.column("TextLog:text").to_pylist() == [["mujoco: interrupted at 0.050 s (interrupted)"]]


def _fail_on_the_fifth_send(monkeypatch, error):
    calls = []
    original = rr.RecordingStream.send_columns

    def failing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 5:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(rr.RecordingStream, "send_columns", failing)
    return calls


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()])
def test_a_failing_write_keeps_the_existing_file_and_leaves_no_partial(tmp_path, monkeypatch, two_plants, error):
    path = tmp_path / "run.rrd"
    write_recording(path, two_plants[:1])
    before = path.read_bytes()
    calls = _fail_on_the_fifth_send(monkeypatch, error)
    with pytest.raises(type(error)):
        write_recording(path, two_plants)
    assert len(calls) == 5
    assert [p.name for p in tmp_path.iterdir()] == ["run.rrd"]
    assert path.read_bytes() == before


def test_a_failing_first_write_leaves_nothing(tmp_path, monkeypatch, two_plants):
    _fail_on_the_fifth_send(monkeypatch, OSError("disk full"))
    with pytest.raises(OSError):
        write_recording(tmp_path / "run.rrd", two_plants)
    assert list(tmp_path.iterdir()) == []


def test_a_failing_rename_leaves_no_partial(tmp_path, monkeypatch, two_plants):
    def refuse(source, destination):
        raise PermissionError(f"cannot replace {destination}")

    monkeypatch.setattr(atomic.os, "replace", refuse)
    with pytest.raises(PermissionError):
        write_recording(tmp_path / "run.rrd", two_plants[:1])
    assert list(tmp_path.iterdir()) == []


def test_disabled_rerun_is_an_error_not_an_empty_file(tmp_path, monkeypatch, two_plants):
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(RuntimeError, match="disabled"):
        write_recording(tmp_path / "run.rrd", two_plants[:1])
    assert list(tmp_path.iterdir()) == []


def _short(plant):
    return make_result(plant, seed=4, duration=0.01)


def _truncated_signal():
    result = _short("mujoco")
    result.signals["zeta"] = result.signals["zeta"][:-1]
    return result


@pytest.mark.parametrize("results, kwargs, field", [
    ([], {}, "results"),
    ([_short("mujoco"), _short("mujoco")], {}, "repeat"),
    ([_short("mu joco")], {}, "plant name"),
    ([_short("a/b")], {}, "plant name"),
    ([_truncated_signal()], {}, "signals['zeta']"),
    ([_short("mujoco")], {"pose_rate": 0.0}, "pose_rate"),
    ([_short("mujoco")], {"series_stride": 0}, "series_stride"),
    ([_short("mujoco")], {"series_stride": 2.5}, "series_stride"),
    ([_short("mujoco")], {"terrain": "ice"}, "terrain"),
])
def test_bad_arguments_raise_value_error_naming_them(tmp_path, results, kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        write_recording(tmp_path / "run.rrd", results, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_reading_an_absent_series_is_a_value_error(recording):
    with pytest.raises(ValueError, match="entity"):
        read_series(recording.path, "/analytic/contact/normal_force")


def test_missing_folders_are_created(tmp_path):
    path = write_recording(tmp_path / "out" / "deeper" / "run.rrd", [_short("mujoco")])
    assert [p.name for p in path.parent.iterdir()] == ["run.rrd"]
    assert read_series(path, "/mujoco/tracking/position_error")[0].size == len(_short("mujoco").time)


# ------------------------------------------------------------------ terrain

# Two overlapping patches (ice first, so it wins where they overlap) on a slope.
TERRAIN = Terrain(floor_friction=0.9, wheel_friction=(0.8, 1.0),
                  patches=(FrictionPatch(x_range=(1.0, 2.0), y_range=(-1.0, 0.5), friction=0.05),
                           FrictionPatch(x_range=(1.5, 4.0), y_range=(0.0, 3.0), friction=0.6)),
                  slope=Slope(angle=0.05, downhill_heading=0.7))


@pytest.fixture(scope="module")
def terrain_recording(two_plants, tmp_path_factory):
    path = tmp_path_factory.mktemp("terrain") / "run.rrd"
    return Recording(write_recording(path, two_plants, terrain=TERRAIN))


def assert_boxes_cover_the_patches(centres, half_sizes, terrain):
    """Each drawn box spans exactly its patch's x and y range (float32 storage: 1e-6 m)."""
    centres, half_sizes = np.asarray(centres)[:, :2], np.asarray(half_sizes)[:, :2]
    expected = np.array([(patch.x_range, patch.y_range) for patch in terrain.patches])  # (n, axis, min/max)
    np.testing.assert_allclose(centres - half_sizes, expected[:, :, 0], atol=1e-6)
    np.testing.assert_allclose(centres + half_sizes, expected[:, :, 1], atol=1e-6)


def rgba(packed):
    """Rerun's packed 0xRRGGBBAA colours -> (n, 4) integers."""
    return np.array([[(c >> shift) & 0xFF for shift in (24, 16, 8, 0)] for c in packed])


def test_patches_are_translucent_slabs_on_the_floor_in_3d(terrain_recording):
    patches = "/terrain/patches"
    centres = np.array(terrain_recording.static(patches, "Boxes3D:centers"))
    half_sizes = np.array(terrain_recording.static(patches, "Boxes3D:half_sizes"))
    assert_boxes_cover_the_patches(centres, half_sizes, TERRAIN)
    np.testing.assert_allclose(centres[:, 2] - half_sizes[:, 2], 0.0, atol=1e-9)  # resting on the floor z = 0
    tops = centres[:, 2] + half_sizes[:, 2]
    assert tops[0] > tops[1] > 0.0  # the first listed (the one that wins) is drawn on top
    assert terrain_recording.static(patches, "Boxes3D:labels") == ["mu = 0.05", "mu = 0.6"]
    colours = rgba(terrain_recording.static(patches, "Boxes3D:colors"))
    assert (colours[:, 3] < 255).all()
    assert colours[0, 2] > colours[1, 2]  # ice is bluer than grip
    assert "/terrain/**" in [q for query in terrain_recording.blueprint_values("ViewContents:query") for q in query]


@pytest.mark.parametrize("plant", ["mujoco", "analytic"])
def test_each_top_view_outlines_the_patches(terrain_recording, plant):
    patches = f"/{plant}/top_view/terrain/patches"  # below the y-flip of /<p>/top_view: world coordinates
    assert_boxes_cover_the_patches(terrain_recording.static(patches, "Boxes2D:centers"),
                                   terrain_recording.static(patches, "Boxes2D:half_sizes"), TERRAIN)
    assert terrain_recording.static(patches, "Boxes2D:labels") == ["mu = 0.05", "mu = 0.6"]


def test_the_slope_is_an_arrow_pointing_downhill_in_both_views(terrain_recording):
    downhill = np.array([np.cos(0.7), np.sin(0.7)])
    (vector_3d,) = terrain_recording.static("/terrain/downhill", "Arrows3D:vectors")
    np.testing.assert_allclose(vector_3d, [*(writer.DOWNHILL_ARROW_LENGTH * downhill), 0.0], atol=1e-6)
    (label,) = terrain_recording.static("/terrain/downhill", "Arrows3D:labels")
    assert "2.86 deg" in label and "gravity" in label
    for plant in ("mujoco", "analytic"):
        (vector_2d,) = terrain_recording.static(f"/{plant}/top_view/terrain/downhill", "Arrows2D:vectors")
        np.testing.assert_allclose(vector_2d, writer.DOWNHILL_ARROW_LENGTH * downhill, atol=1e-6)
    assert terrain_recording.static("/terrain", "slope_angle") == pytest.approx([0.05])
    assert terrain_recording.static("/terrain", "floor_friction") == pytest.approx([0.9])


def test_a_negative_slope_angle_points_the_arrow_the_other_way(tmp_path):
    terrain = Terrain(slope=Slope(angle=-0.1, downhill_heading=0.0))
    recording = Recording(write_recording(tmp_path / "uphill.rrd", [_short("mujoco")], terrain=terrain))
    (vector,) = recording.static("/terrain/downhill", "Arrows3D:vectors")
    np.testing.assert_allclose(vector, [-writer.DOWNHILL_ARROW_LENGTH, 0.0, 0.0], atol=1e-6)


def test_level_ground_without_patches_draws_no_patch_or_arrow(tmp_path):
    recording = Recording(write_recording(tmp_path / "plain.rrd", [_short("mujoco")], terrain=Terrain()))
    terrain_entities = {e for e in recording.entities if "terrain" in e}
    assert terrain_entities == {"/terrain"}
    assert recording.static("/terrain", "floor_friction") == pytest.approx([1.0])


def test_without_a_terrain_nothing_of_it_is_logged(recording):
    assert not [e for e in recording.entities if "terrain" in e]


def test_reference_weights_are_a_flat_series_in_both_weight_plots(tmp_path, two_plants):
    weights = np.arange(9.0)
    recording = Recording(write_recording(tmp_path / "ref.rrd", two_plants, reference_weights=weights))
    for result in two_plants:
        times, logged = recording.column(f"/{result.plant}/learning/reference_weights", "Scalars:scalars")
        np.testing.assert_allclose(times, [result.time[0], result.time[-1]], atol=1e-9)
        np.testing.assert_array_equal(logged, [weights, weights])
    names = recording.static("/mujoco/learning/reference_weights", "SeriesLines:names")
    assert names == [f"mujoco LQR W* {term}" for term in paper_basis().labels]
    queries = [tuple(q) for q in recording.blueprint_values("ViewContents:query")]
    for signal in ("critic_weights", "actor_weights"):
        assert (f"/mujoco/signals/{signal}", "/mujoco/learning/reference_weights",
                f"/analytic/signals/{signal}", "/analytic/learning/reference_weights") in queries


def test_read_all_series_equals_read_series_for_every_entity(recording):
    every = read_all_series(recording.path)
    scalar_entities = {e for e in recording.entities if any(
        c.entity_path == e and not c.is_static and "Scalars:scalars" in c.to_record_batch().schema.names
        for c in recording.chunks)}
    assert set(every) == scalar_entities and "/mujoco/tracking/position_error" in every
    for entity, (times, values) in every.items():
        expected_times, expected = read_series(recording.path, entity)
        np.testing.assert_array_equal(times, expected_times)
        np.testing.assert_array_equal(values, expected)


def test_the_dashboard_frames_the_robot_and_the_whole_path(recording, two_plants):
    assert recording.blueprint_values("EyeControls3D:tracking_entity") == [["/mujoco/robot/ring"]]
    ((bounds,),) = recording.blueprint_values("VisualBounds2D:range")
    for result in two_plants:  # the top view's (x, -y) bounds hold every drawn point of both plants
        for points in (result.states[:, :2], result.reference[:, :2], result.tracked_point):
            assert bounds["x_range"][0] <= points[:, 0].min() and points[:, 0].max() <= bounds["x_range"][1]
            assert bounds["y_range"][0] <= -points[:, 1].max() and -points[:, 1].min() <= bounds["y_range"][1]
    # The steady-state panel starts where the first plant's window does (without windows: half its run).
    ((steady,),) = recording.blueprint_values("VisibleTimeRanges:ranges")
    assert steady["range"]["start"] == pytest.approx(min(0.5 * r.time[-1] for r in two_plants) * 1e9)


def test_legends_only_where_they_fit_and_never_over_the_data(recording, two_plants):
    visible = recording.blueprint_values("PlotLegend:visible")
    assert [True] in visible and [False] in visible  # a few lines: named; the 9 weights per plant: hidden
    # The whole-run error's legend gets room above the data, and the range holds two labelled steps.
    error = np.concatenate([r.position_error for r in two_plants])
    (view,) = [v for name, v in recording.views().items() if name.startswith("position error, whole run")]
    bottom, top = view["ScalarAxis:range"][0]
    low, high = error.min(), error.max()
    assert bottom <= low and top >= high + 0.3 * (high - low)
    assert labelled(bottom, top, 4.0)


def labelled(bottom, top, max_steps):
    """The viewer labels [bottom, top] twice or more: two multiples of a power of ten inside, at most
    ``max_steps`` of them (with the 3% margins) in the range, so that the labels stand apart."""
    return any(np.floor(top / step + 1e-9) - np.ceil(bottom / step - 1e-9) >= 1
               and (top - bottom) / step <= 1.07 * max_steps for step in 10.0 ** np.arange(-12, 12))


@pytest.mark.parametrize("max_steps", [4.5, 7.0])
def test_a_range_holds_at_least_two_labelled_steps(max_steps):
    # (-0.2, 0.7): the ice patch's chassis tilt, 9 steps of 0.1 and one multiple of 1: it showed a lone "0".
    for low, high in ((0.0, 5.3), (-0.0116, -0.0110), (2e-4, 2.4e-3), (-1.2, 1.5), (0.5, 0.52), (0.0, 0.0),
                      (-8.0, 32.8), (-0.2, 0.7), (-0.227, 0.727), (0.01, 0.012)):
        bottom, top = blueprint._tick_range(low, high, max_steps)
        # not a decade wider (a constant: +-1 about it)
        assert bottom <= low and high <= top and top - bottom <= 2.5 * ((high - low) or 2.0), (low, high, bottom, top)
        assert labelled(bottom, top, max_steps), (low, high, bottom, top)
    assert blueprint._tick_range(0.0, 5.3, 7.0)[1] < 6  # where the height can label 6 steps of 1, no wider


def layout(recording):
    """Every time-series view by name: (its height in points at ``blueprint.TAB_PX``, "half" or "full" width)."""
    reader = RrdReader(recording.path)
    containers, views = {}, {}
    for chunk in reader.stream(store=recording.blueprints[0]).to_chunks():
        batch = chunk.to_record_batch()
        values = {name: batch.column(name).to_pylist()[-1] for name in batch.schema.names if ":" in name}
        (containers if chunk.entity_path.startswith("/container/") else views)[chunk.entity_path.strip("/")] = values
    tabs = [c for c in containers.values() if (c.get("ContainerBlueprint:display_name") or [None])[0] in blueprint.TABS]
    placed = {}
    for tab in tabs:
        children, shares = tab["ContainerBlueprint:contents"], tab["ContainerBlueprint:row_shares"]
        for child, share in zip(children, shares):
            height = share / sum(shares) * blueprint.TAB_PX
            members = containers[child]["ContainerBlueprint:contents"] if child in containers else [child]
            for member in members:
                placed[views[member]["ViewBlueprint:display_name"][0]] = (height, "half" if len(members) > 1 else "full")
    return placed


def test_every_legend_fits_its_plot_every_title_its_width_and_every_y_axis_gets_two_labels(recording):
    """At the screenshots' size: a plot's height holds its legend, its title is short enough for its
    pane, its y range holds two labelled steps far enough apart for the plot's height."""
    placed, views = layout(recording), recording.views()
    assert len(placed) >= 15 and {width for _, width in placed.values()} == {"half", "full"}
    for name, (height, width) in placed.items():
        view = views[name]
        if view["PlotLegend:visible"] == [True]:
            lines = sum(len(recording.static(query, "SeriesLines:names")) for query in view["ViewContents:query"])
            assert height >= blueprint.needed_height(lines), name
        assert len(name) <= blueprint.TITLE_CHARS[width], name
        bottom, top = view["ScalarAxis:range"][0]
        assert labelled(bottom, top, blueprint.labelled_steps(height)) or (bottom, top) in blueprint._FIXED_RANGES.values(), name


def test_a_flat_tilt_gets_the_least_span_of_its_unit_not_its_noise(tmp_path):
    """A level run's chassis tilt is 1e-6 rad of solver noise: shown as a flat line at 0 in +-0.01 rad."""
    result = make_result("mujoco", seed=3, duration=0.5)
    result.tilt[:] = 1e-6 * np.random.default_rng(3).standard_normal(result.tilt.shape)
    path = tmp_path / "flat.rrd"
    write_recording(path, [result])
    (tilt,) = [v for name, v in Recording(path).views().items() if name.startswith("chassis tilt [rad]")]
    bottom, top = tilt["ScalarAxis:range"][0]
    assert top - bottom >= blueprint.MIN_SPANS["rad"] and bottom < -0.005 and top > 0.005
    assert labelled(bottom, top, 4.0)


def test_the_status_panel_shows_the_time_and_the_line_only(recording):
    """Each line names its plant and how the run ended: the entity path and level columns are hidden."""
    (columns,) = recording.blueprint_values("TextLogColumns:text_log_columns") or [None]
    shown = {column["kind"]: column["visible"] for column in columns}
    assert shown == {1: False, 2: False, 3: True}  # entity path, level, body


def test_dashboard_for_screenshots_opens_a_tab_at_the_end(tmp_path, two_plants):
    path = tmp_path / "learning.rbl"
    blueprint.dashboard(two_plants, active_tab="learning", at_end=True, reference_weights=np.ones(9)).save("wmr-mj", path)
    reader = RrdReader(path)
    batches = [c.to_record_batch() for c in reader.stream(store=reader.blueprints()[0]).to_chunks()]
    names = {n for b in batches for n in b.schema.names}
    assert {"TimePanelBlueprint:play_state", "ContainerBlueprint:active_tab"} <= names
    queries = [tuple(q) for b in batches if "ViewContents:query" in b.schema.names
               for (q,) in [b.column("ViewContents:query").to_pylist()]]
    assert ("/mujoco/signals/critic_weights", "/mujoco/learning/reference_weights",
            "/analytic/signals/critic_weights", "/analytic/learning/reference_weights") in queries


def test_whole_run_tilt_and_lift_metrics_sit_beside_the_run_info(tmp_path):
    result = make_result("mujoco", seed=7, duration=0.05)
    whole = metrics.compute(result).whole_run
    path = tmp_path / "metrics.rrd"
    with writer.RecordingWriter(path) as recording_writer:
        consumer = recording_writer.plant("mujoco")
        consumer(Chunk(result, 0, True))
        recording_writer.log_metrics("mujoco", 0.0, 0.001, whole)
    logged = {}
    for chunk in Recording(path).chunks:
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/mujoco" and chunk.is_static:
            logged.update({name: batch.column(name).to_pylist()[-1] for name in batch.schema.names})
    for name in writer.TILT_AND_LIFT_METRICS:
        (key,) = [k for k in logged if k.endswith(name)]
        assert logged[key] == [pytest.approx(getattr(whole, name))]
    assert whole.airborne_tipping > 0.0 and whole.peak_roll > 0.0
