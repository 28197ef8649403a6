"""World: .map parsing, side files, layout errors, allocation, sensing."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.errors import LayoutError
from vah.sensing import bresenham, visibility
from vah.world import allocate, load_layout, parse_map, read_map, station_quotas
from vah.world.layout import load_side_file


def test_real_movingai_map(maps_dir):
    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    assert (g.width, g.height) == (161, 63)
    assert len(g.free_ids()) == 5699
    assert g.blocked[g.id((0, 0))] and not g.blocked[g.id((1, 1))]


def test_crlf_and_chars():
    g = parse_map("type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n.GS\r\n@OT\r\n")
    assert [g.blocked[i] for i in range(6)] == [0, 0, 0, 1, 1, 1]


@pytest.mark.parametrize(
    "text, needle",
    [
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", "ragged"),
        ("type octile\nheight 3\nwidth 3\nmap\n...\n...\n", "height 3 but 2"),
        ("type octile\nheight 1\nwidth 3\nmap\n.x.\n", "unknown character 'x' at cell (1, 0)"),
        ("type octile\nwidth 3\nmap\n...\n", "lacks 'height'"),
    ],
)
def test_map_errors_name_line_and_cell(text, needle):
    with pytest.raises(LayoutError) as e:
        parse_map(text, "bad.map")
    assert needle in str(e.value) and "bad.map" in str(e.value)


def _side(tmp_path, body: str, grid: str = "....\n.@..\n....\n"):
    (tmp_path / "m.map").write_text(f"type octile\nheight 3\nwidth 4\nmap\n{grid}")
    p = tmp_path / "m.toml"
    p.write_text('map = "m.map"\n' + body)
    return p


def test_station_on_blocked_cell(tmp_path):
    p = _side(tmp_path, "pickups = [[0, 0]]\ndropoffs = [\n  [1, 1],\n]\nstarts = [[3, 2]]\n")
    with pytest.raises(LayoutError) as e:
        load_side_file(p)
    assert f"{p}:4" in str(e.value) and "(1, 1)" in str(e.value) and "blocked" in str(e.value)


def test_unreachable_station(tmp_path):
    p = _side(
        tmp_path,
        "pickups = [[0, 0]]\ndropoffs = [[3, 0]]\nstarts = [[3, 2]]\n",
        grid=".@..\n@@..\n....\n",
    )
    with pytest.raises(LayoutError, match="unreachable"):
        load_side_file(p)


def test_too_few_dropoffs_for_the_fleet(tmp_path):
    p = _side(tmp_path, "pickups = [[0, 0]]\ndropoffs = [[3, 0]]\nstarts = [[3, 2], [2, 2]]\n")
    lay = load_side_file(p)
    with pytest.raises(LayoutError, match="too few drop-offs"):
        allocate(lay, 2)


def test_default_layout_follows_spec():
    lay = load_layout()
    g = lay.grid
    assert (g.width, g.height) == (48, 28)
    assert len(lay.pickups) == 3 and len(lay.dropoffs) >= 12 and len(lay.starts) >= 12
    assert all(g.blocked[g.id((x, 0))] and g.blocked[g.id((x, 27))] for x in range(48))
    # one-cell aisles between shelf blocks: a free cell with shelves left and right
    aisles = [
        c for c in g.free_ids() if g.blocked[c - 1] and g.blocked[c + 1] and 4 <= c // 48 <= 22
    ]
    assert len(aisles) > 50


def test_allocation_is_deterministic_and_balanced():
    lay = load_layout()
    a, b = allocate(lay, 12), allocate(lay, 12)
    assert a == b
    assert sorted(j.station for j in a.jobs) == [0] * 4 + [1] * 4 + [2] * 4
    assert len({j.dropoff for j in a.jobs}) == 12
    assert station_quotas(7, 3) == [3, 2, 2]
    assert sorted(j.station for j in allocate(lay, 7).jobs) == [0, 0, 0, 1, 1, 2, 2]


def test_generated_stations_are_seeded(maps_dir):
    a = load_layout(maps_dir / "warehouse-10-20-10-2-1.map", robots=20, seed=3)
    b = load_layout(maps_dir / "warehouse-10-20-10-2-1.map", robots=20, seed=3)
    assert a.generated and a.pickups == b.pickups and len(a.dropoffs) == 20
    assert allocate(a, 20) == allocate(b, 20)


def test_line_of_sight():
    g = parse_map("type octile\nheight 3\nwidth 5\nmap\n.....\n..@..\n.....\n")
    v = visibility(g, 2)
    c = g.id
    assert v.observes(c((0, 1)), c((1, 1)))
    assert not v.observes(c((1, 1)), c((3, 1)))  # the pillar at (2, 1) blocks
    assert v.observes(c((1, 0)), c((3, 0)))
    assert not v.observes(c((0, 0)), c((3, 0)))  # beyond rho
    assert bresenham((0, 0), (2, 1))[0] == (0, 0) and bresenham((0, 0), (2, 1))[-1] == (2, 1)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(1, 14),
    st.integers(1, 14),
    st.floats(0.0, 1.0),
    st.integers(0, 2**31 - 1),
)
def test_morph_equals_scipy_ndimage(h, w, p, seed):
    """`vah.world.morph` gives exactly ndimage's labels (numbering included) and
    taxicab distance transform, without importing scipy.ndimage at start-up."""
    import numpy as np
    from scipy import ndimage

    from vah.world import morph

    rng = np.random.default_rng(seed)
    free = rng.random((h, w)) < p
    a, n = ndimage.label(free)
    b, m = morph.label(free)
    assert n == m
    assert (a == b).all()
    assert b.dtype == np.int32 and b.flags.writeable
    if morph._native is not None:  # the scipy.sparse path, used without the compiled one
        keep, morph._native = morph._native, None
        try:
            b, m = morph.label(free)
        finally:
            morph._native = keep
        assert n == m and (a == b).all()
    zero = rng.random((h, w)) < p / 3
    want = ndimage.distance_transform_cdt((~zero).astype(np.int8), metric="taxicab")
    assert (morph.manhattan(zero) == want).all()


def test_start_up_imports_no_scipy_sparse():
    """The CLI and a component labelling import no scipy.sparse (0.4 s of a process's
    start) when the compiled flood fill is built."""
    import subprocess
    import sys

    from vah.world import morph

    if morph._native is None:
        pytest.skip("built without the compiled modules: labels come from scipy.sparse")
    code = (
        "import sys, numpy as np, vah.cli; from vah.world import morph; "
        "morph.label(np.ones((3, 4), dtype=bool)); print('scipy.sparse' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]


def test_lsap_is_scipys_solver_without_scipy_optimize():
    import subprocess
    import sys

    code = (
        "import sys; from vah.world.lsap import linear_sum_assignment as f; "
        "import numpy as np; r, c = f(np.array([[4., 1.], [2., 3.]])); "
        "print(list(c), 'scipy.optimize' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.replace("np.int64(", "").replace(")", "").split() == ["[1,", "0]", "False"]
