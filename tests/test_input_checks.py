"""Nothing silently wrong: every parameter checked against the time step, a run whose
overlaps grow too large stopped, and every input checked where it enters (API and files),
each refusal naming what to change."""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from granarch.analysis.contacts import find_contacts
from granarch.analysis.static import static_supports
from granarch.analysis.structure import structure
from granarch.engine.params import (
    DAMPING_BOUND,
    DT_PER_CONTACT,
    STATIC_OVERLAP_BOUND,
    time_step_problem,
)
from granarch.io.config import ConfigError, RunConfig, load_config
from granarch.io.positions_csv import PositionsFileError, read_positions_csv
from scenes import (
    TINY_TOML,  # tests/ is on sys.path
    two_disk_collision,
)

BOX = ga.Box(width=2.0)


# ---------------------------------------------------------------- stability of the step


@pytest.mark.parametrize("params, name", [
    ({"kn": 1e-3}, "kn"),          # overlaps of half a diameter, every tap "settled"
    ({"gamma_s": 1e5}, "gamma_s"),  # an over-damped explicit tangential step
    ({"gamma_n": 1e5}, "gamma_n"),  # blew up as "a disk left the box"
])
def test_every_parameter_is_checked_against_the_step(params, name):
    with pytest.raises(ValueError, match=rf"^{name} = ") as info:
        ga.Simulation.from_arrays([[1.0, 1.0]], box=BOX, params=ga.ContactParams(**params))
    assert info.value.name == name
    # the run config refuses it when it is read, naming its keys
    with pytest.raises(ConfigError, match=rf"^contact\.{name} = "):
        RunConfig().replace(**{f"contact.{name}": params[name]})


def test_time_step_itself_is_named():
    with pytest.raises(ConfigError, match=r"integration\.dt = 0\.001 is larger than 1/20 of "
                       "the contact time"):
        RunConfig().replace(**{"integration.dt": 1e-3})


def test_the_papers_values_pass_comfortably():
    p, dt, m = ga.ContactParams(), 1e-4, 1.0
    assert time_step_problem(p, dt) is None
    tc = min(p.contact_time(m), p.contact_time(m, wall=True))
    assert tc / dt > 4 * DT_PER_CONTACT  # 95 steps per contact
    normal = (p.kn * dt**2 + 2 * p.gamma_n * dt) / (m / 2)
    tangential = (p.ks * dt**2 + 2 * p.gamma_s * dt) / (m / 6)
    assert normal == pytest.approx(0.122) and tangential == pytest.approx(0.244)
    assert max(normal, tangential) < DAMPING_BOUND / 4
    assert m / p.kn < STATIC_OVERLAP_BOUND / 1000
    RunConfig()  # the defaults are a valid config
    # and a polydisperse bed of the silo (radii 0.45 to 0.55) too
    RunConfig().replace(**{"bed.polydispersity": 0.1})


def test_the_bound_is_just_inside_the_limit_the_formula_gives():
    """The largest gamma_n the check lets through at dt = 1e-4 and the one it names."""
    p = ga.ContactParams(gamma_n=2400.0)  # S = (1e-3 + 0.48) / 0.5 = 0.962
    assert time_step_problem(p, 1e-4) is None
    name, msg = time_step_problem(ga.ContactParams(gamma_n=2600.0), 1e-4)
    assert name == "gamma_n" and "gamma_n <= 2.5e+03" in msg


def _collide(gamma_n: float) -> float:
    """Kinetic energy after / before a head-on collision integrated with ``gamma_n`` (the
    check bypassed: the law replaced after construction)."""
    sim = two_disk_collision(0.5)
    sim.params = ga.ContactParams(gamma_n=gamma_n)
    ke0 = sim.kinetic_energy()
    sim.run(3000)
    return sim.kinetic_energy() / ke0


def _roll(gamma_s: float) -> float:
    """Speed after / before 300 steps of a disk sliding on the base with ``gamma_s`` and no
    Coulomb cap (mu huge): the tangential spring-dashpot alone, M_t = m/3."""
    sim = ga.Simulation.from_arrays([[2.0, 0.5 - 1e-5]], [[0.3, 0.0]],
                                    box=ga.Box(width=4.0, walls=False))
    sim.params = ga.ContactParams(gamma_s=gamma_s, mu=1e6)
    sim.run(300)
    return abs(sim.velocities[0, 0]) / 0.3


def test_stability_limit_of_the_explicit_step_is_the_derived_one():
    """S = (k dt^2 + 2 gamma dt) / M < 4: for the normal spring of a pair (M = 1/2) the
    limit is gamma_n = 9995, for the tangential one of a disk on the base (M_t = 1/3,
    rotation included) gamma_s = 6663, at dt = 1e-4."""
    p, dt = ga.ContactParams(), 1e-4
    lim_n = (4 - p.kn * dt**2 / 0.5) * 0.5 / (2 * dt)
    lim_s = (4 - p.ks * dt**2 * 3) / 3 / (2 * dt)
    assert lim_n == pytest.approx(9995.0) and lim_s == pytest.approx(6663.3, abs=0.1)
    assert _collide(0.99 * lim_n) < 1e-6  # just inside: damped, they stick
    assert _collide(1.01 * lim_n) > 1.0   # just outside: energy gained
    assert _roll(0.99 * lim_s) == pytest.approx(2.0 / 3.0, abs=0.02)  # rolls, still ringing
    assert _roll(1.2 * lim_s) > 10.0  # outside: it blows up


def test_soft_spring_deep_overlaps_stop_the_run_naming_kn():
    """kn = 40 passes the single-disk static check (0.025 d) but the bed sinks into itself:
    the overlap watch stops it at a chunk boundary, the Simulation back as it was."""
    sim = ga.random_initial(48, width=5.0, height=30.0, seed=1,
                            params=ga.ContactParams(kn=40.0, gamma_n=5.0))
    before = sim.positions.copy()
    with pytest.raises(ga.SimulationError, match=r"overlap by .* more than 0\.1 d.*kn = 40"):
        sim.run(100_000, chunk=10_000)
    assert sim.step_count == 0 and np.array_equal(sim.positions, before)


def test_paper_bed_runs_without_the_watch_firing(small_bed):
    sim = small_bed.copy()
    sim.tap(2.0)  # lift, impact and rest


# ---------------------------------------------------------------- vibration frequency


def test_silo_frequency_against_the_step():
    with pytest.raises(ConfigError, match=r"silo\.frequency = 500 is too high for "
                       r"integration\.dt = 0\.0001"):
        RunConfig().replace(**{"protocol.kind": "silo", "silo.frequency": 500.0})
    RunConfig().replace(**{"protocol.kind": "silo", "silo.frequency": 499.0})
    sim = ga.Simulation.from_arrays([[1.0, 0.5]], box=BOX)
    with pytest.raises(ValueError, match=r"^frequency = 600 is too high for dt"):
        sim.vibrate(1.0, 10, frequency=600.0)
    assert sim.vibrate(1.0, 10, frequency=500.0) == 10  # a period of exactly 20 steps


# ---------------------------------------------------------------- analysis inputs


def _bed():
    pos = np.array([[0.5, 0.5], [1.5, 0.5], [1.0, 1.36]])
    return pos, ga.Box(width=2.0)


@pytest.mark.parametrize("tol", [float("nan"), -0.01, float("inf"), "0.1"])
@pytest.mark.parametrize("func", ["static_supports", "structure", "find_contacts"])
def test_contact_tol_is_checked_by_the_api(func, tol):
    pos, box = _bed()
    with pytest.raises(ValueError, match="contact_tol"):
        if func == "static_supports":
            static_supports(pos, 0.5, box, contact_tol=tol)
        elif func == "structure":
            structure(positions=pos, radii=0.5, left=[-1, -1, 0], right=[-1, -1, 1], box=box,
                      contact_tol=tol)
        else:
            find_contacts(pos, 0.5, box, tol)


def test_box_and_its_walls_are_checked():
    pos, _ = _bed()
    with pytest.raises(TypeError, match="box must be a granarch.Box"):
        static_supports(pos, 0.5, 2.0)
    with pytest.raises(TypeError, match="box must be a granarch.Box"):
        structure(positions=pos, radii=0.5, left=[-1] * 3, right=[-1] * 3, box={"width": 2})
    for name in ("walls", "base", "left_wall", "right_wall"):
        with pytest.raises(TypeError, match=rf"Box\.{name} must be true or false"):
            ga.Box(**{name: "no"})
    assert ga.Box(walls=np.bool_(False)).walls is False


@pytest.mark.parametrize("func", ["static_supports", "structure", "from_arrays"])
def test_nan_radii_and_coincident_centres_are_named(func):
    pos, box = _bed()

    def call(p, r):
        if func == "static_supports":
            return static_supports(p, r, box)
        if func == "structure":
            return structure(positions=p, radii=r, left=[-1] * 3, right=[-1] * 3, box=box)
        return ga.Simulation.from_arrays(p, radii=r, box=box, overlap_tol=2.0)

    with pytest.raises(ValueError, match=r"radii.*(finite|non-finite).*disk 1"):
        call(pos, [0.5, float("nan"), 0.5])
    with pytest.raises(ValueError, match="radii"):
        call(pos, float("nan"))
    same = pos.copy()
    same[2] = same[0]
    with pytest.raises(ValueError, match=r"0 and 2 have the same centre \(0\.5, 0\.5\)"):
        call(same, 0.5)


# ---------------------------------------------------------------- files


def _csv(tmp_path, text: str | bytes, name="p.csv"):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


@pytest.mark.parametrize("bad", ["1_0", "0x1p3", " 1 0", "1e", "--1", "½", "١"])
def test_csv_numbers_are_csv_numbers(tmp_path, bad):
    p = _csv(tmp_path, f"x,y\n0.5,0.5\n{bad},0.5\n")
    with pytest.raises(PositionsFileError, match=r"p\.csv:3: column 'x'.*is not a number"):
        read_positions_csv(p, width=20.0)


@pytest.mark.parametrize("good", ["1.5", "+1.5", "1.", ".5e1", "15E-1", " 1.5 "])
def test_csv_accepts_every_csv_number(tmp_path, good):
    p = _csv(tmp_path, f"x,y\n{good},0.5\n")
    pos, _, _ = read_positions_csv(p, width=20.0)
    assert math.isclose(pos[0, 0], float(good))


def test_csv_byte_order_mark_is_accepted(tmp_path):
    p = _csv(tmp_path, b"\xef\xbb\xbfx,y,radius\r\n0.5,0.5,0.5\r\n1.5,0.5,0.5\r\n")
    pos, rad, _ = read_positions_csv(p, width=3.0)
    assert pos.tolist() == [[0.5, 0.5], [1.5, 0.5]] and rad.tolist() == [0.5, 0.5]


def test_csv_not_utf8_names_file_and_line(tmp_path):
    p = _csv(tmp_path, b"x,y\n0.5,0.5\n# caf\xe9\n1.5,0.5\n")
    with pytest.raises(PositionsFileError, match=r"p\.csv:3: not UTF-8 text: byte 0xe9"):
        read_positions_csv(p, width=3.0)


def test_csv_nan_radius_and_coincident_centres(tmp_path):
    p = _csv(tmp_path, "x,y,radius\n0.5,0.5,nan\n")
    with pytest.raises(PositionsFileError, match=r"p\.csv:2: column 'radius'.*not finite"):
        read_positions_csv(p, width=3.0)
    p = _csv(tmp_path, "x,y\n0.5,0.5\n1.5,0.5\n0.5,0.5\n")
    with pytest.raises(PositionsFileError, match=r"p\.csv:2: disks on lines 2 and 4 have the "
                       "same centre"):
        read_positions_csv(p, width=3.0, overlap_tol=5.0)


def test_toml_not_utf8_names_the_file(tmp_path):
    p = tmp_path / "run.toml"
    p.write_bytes(b"seed = 1\n# r\xe9glage\n[bed]\nn = 10\n")
    with pytest.raises(ConfigError, match=r"run\.toml:2: not UTF-8 text"):
        load_config(p)
    from granarch.cli.main import main

    assert main(["anneal", str(p), "-o", str(tmp_path / "x.h5")]) == 2


@pytest.mark.parametrize("keys", [["protocol.dgamma=1e-12"], ["protocol.cycles=1000000000"]])
def test_absurd_plans_are_estimated_and_refused_without_yes(tmp_path, capsys, keys):
    from granarch.cli.main import main

    sets = [a for k in keys for a in ("--set", k)]
    out = tmp_path / "x.h5"
    assert main(["anneal", str(TINY_TOML), *sets, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "taps of 48 disks, about" in err and "years of one core; pass --yes" in err
    assert not out.exists() and not (tmp_path / "x.h5.taps").exists()
    # with --yes the schedule itself is refused before any work, not a MemoryError
    assert main(["-q", "anneal", str(TINY_TOML), *sets, "--yes", "-o", str(out)]) == 2
    assert "more than granarch schedules" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".h5"])
def test_no_command_writes_through_a_symlink(tmp_path, capsys, suffix):
    from granarch.cli.main import main

    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    link = tmp_path / f"link{suffix}"
    link.symlink_to(precious)
    assert main(["-q", "deposit", "--n", "20", "--width", "5", "-o", str(link),
                 "--overwrite"]) == 2
    assert "is a symbolic link" in capsys.readouterr().err
    assert precious.read_text() == "keep me"


def test_a_run_never_replaces_its_own_config(tmp_path, capsys):
    from granarch.cli.main import main

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML.read_text())
    assert main(["-q", "anneal", str(cfg), "-o", str(cfg), "--overwrite"]) == 2
    assert "is the config the command reads" in capsys.readouterr().err
    assert cfg.read_text() == TINY_TOML.read_text()


def test_empty_configs_are_refused_and_a_byte_order_mark_is_read(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("# nothing here\n\n")
    with pytest.raises(ConfigError, match=r"empty\.toml: the config is empty"):
        load_config(empty)
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeff".encode() + TINY_TOML.read_bytes())
    assert load_config(bom) == load_config(TINY_TOML)


def test_walls_too_fast_for_the_step_are_refused_by_config_and_api():
    with pytest.raises(ConfigError, match=r"protocol\.gamma = 1e\+09 moves the base .* at "
                       r"most 200"):
        RunConfig().replace(**{"protocol.kind": "fixed", "protocol.gamma": 1e9})
    with pytest.raises(ConfigError, match=r"silo\.gamma = 1e\+06 moves the base"):
        RunConfig().replace(**{"protocol.kind": "silo", "silo.restart": "vibrate",
                               "silo.gamma": 1e6})
    with pytest.raises(ConfigError, match=r"bed\.width must be <= 100000"):
        RunConfig().replace(**{"bed.width": 1e300})
    RunConfig().replace(**{"protocol.kind": "fixed", "protocol.gamma": 6.41})  # the paper's
    sim = ga.Simulation.from_arrays(np.array([[1.0, 0.5]]), box=ga.Box(width=2.0))
    with pytest.raises(ValueError, match=r"gamma = 1e\+09 moves the base"):
        sim.tap(1e9)
    with pytest.raises(ValueError, match=r"gamma = 1e\+06 moves the base"):
        sim.vibrate(1e6, 10, frequency=0.5)


def test_python_dash_m_granarch_is_the_command_line():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "granarch", "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert out.startswith("granarch ")


def test_the_library_writers_refuse_a_symlink_too(tmp_path):
    from granarch.io.statefile import write_state
    from granarch.io.store import ArchiveError
    from granarch.io.tables import write_csv, write_json

    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    sim = ga.Simulation.from_arrays(np.array([[1.0, 0.5]]), box=ga.Box(width=2.0))
    for name, write in (("a.csv", lambda p: write_csv(p, {"x": [1.0]})),
                        ("a.json", lambda p: write_json(p, {"x": 1})),
                        ("a.npz", lambda p: write_state(p, sim.state_dict()))):
        link = tmp_path / name
        link.symlink_to(precious)
        with pytest.raises(ArchiveError, match=rf"{name}: the (state )?file is a symbolic link"):
            write(link)
    assert precious.read_text() == "keep me"
