"""Reading β files: every accepted format, padding and every rejected input."""

import pickle

import numpy as np
import pytest

from skel2mjcf.io.betas import BetasError, BetasPaddingWarning, load_betas, validate_betas


def test_npy_single_row(tmp_path):
    b = np.arange(10, dtype=np.float32) / 10
    np.save(tmp_path / "b.npy", b)
    out = load_betas(tmp_path / "b.npy")
    assert out.shape == (1, 10) and out.dtype == np.float64
    np.testing.assert_allclose(out[0], b, atol=1e-7)


def test_npy_batch(tmp_path):
    b = np.random.default_rng(0).normal(size=(3, 10))
    np.save(tmp_path / "b.npy", b)
    np.testing.assert_array_equal(load_betas(tmp_path / "b.npy"), b)


def test_npz_key_and_single_array(tmp_path):
    b = np.ones((2, 10))
    np.savez(tmp_path / "k.npz", betas=b, other=np.zeros(3))
    np.savez(tmp_path / "s.npz", whatever=b * 2)
    np.testing.assert_array_equal(load_betas(tmp_path / "k.npz"), b)
    np.testing.assert_array_equal(load_betas(tmp_path / "s.npz"), b * 2)


def test_npz_ambiguous_keys(tmp_path):
    np.savez(tmp_path / "a.npz", x=np.ones(10), y=np.ones(10))
    with pytest.raises(BetasError, match=r"a\.npz"):
        load_betas(tmp_path / "a.npz")


def test_text_whitespace_comma_and_comments(tmp_path):
    p = tmp_path / "b.txt"
    p.write_text("# subject list\n1 2 3 4 5 6 7 8 9 10\n1,2,3,4,5,6,7,8,9,0  # second\n\n")
    out = load_betas(p)
    assert out.shape == (2, 10)
    assert out[1, 9] == 0.0 and out[0, 9] == 10.0


def test_short_rows_are_padded_with_warning(tmp_path):
    p = tmp_path / "b.txt"
    p.write_text("0.5 -1.0\n")
    with pytest.warns(BetasPaddingWarning, match="zero-padding"):
        out = load_betas(p)
    np.testing.assert_array_equal(out, [[0.5, -1.0] + [0.0] * 8])


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty"),
        ("# only a comment\n", "no β values"),
        ("1 2 x\n", "not numeric"),
        (" ".join(["1"] * 11) + "\n", "11 β values"),
        ("1 2 nan\n", "NaN or Inf"),
        ("1 2 inf\n", "NaN or Inf"),
        ("1 2\n1 2 3\n", "different numbers"),
    ],
)
def test_bad_text_files(tmp_path, content, match):
    p = tmp_path / "bad.txt"
    p.write_text(content)
    with pytest.raises(BetasError, match=match) as info:
        load_betas(p)
    assert "bad.txt" in str(info.value)


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(BetasError, match="no such"):
        load_betas(tmp_path / "nope.npy")
    p = tmp_path / "b.json"
    p.write_text("[1]")
    with pytest.raises(BetasError, match="unknown β file type"):
        load_betas(p)


def test_bad_arrays(tmp_path):
    np.save(tmp_path / "s.npy", np.array(["a"] * 10))
    with pytest.raises(BetasError, match="numeric"):
        load_betas(tmp_path / "s.npy")
    np.save(tmp_path / "c.npy", np.zeros((2, 2, 10)))
    with pytest.raises(BetasError, match="shape"):
        load_betas(tmp_path / "c.npy")
    np.save(tmp_path / "e.npy", np.zeros((0, 10)))
    with pytest.raises(BetasError, match="empty"):
        load_betas(tmp_path / "e.npy")
    (tmp_path / "broken.npy").write_bytes(b"not an npy file")
    with pytest.raises(BetasError, match=r"broken\.npy"):
        load_betas(tmp_path / "broken.npy")


def test_betas_error_is_value_error():
    with pytest.raises(ValueError):
        validate_betas(np.zeros(12))


def _npy_bytes(array: np.ndarray, tmp_path) -> bytes:
    np.save(tmp_path / "scratch.npy", array)
    return (tmp_path / "scratch.npy").read_bytes()


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("b.npy", b"0.1 0.2\n", r"not a NumPy \.npy file \(it starts with '0\.1 0\.2\\n': text"),
        ("b.npy", pickle.dumps([0.0] * 10), r"not a NumPy \.npy file .* a Python pickle, which "
         "skel2mjcf refuses to load for safety"),
        ("b.npy", b"PK\x03\x04\x14\x00", r"not a NumPy \.npy file .* a zip archive"),
        ("b.npy", b"\x93NUM", r"a truncated \.npy file \(it ends after 4 bytes\)"),
        ("b.npz", b"1 2 3", r"not a NumPy \.npz file \(it starts with '1 2 3': text"),
        ("b.txt", b"\x80\x04\x95\xff", r"not a text file .* a Python pickle"),
    ],
)  # fmt: skip
def test_files_that_are_not_what_their_name_says(tmp_path, name, content, match):
    """Each is named for what it is not: the message says what it is, never how to unpickle."""
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(BetasError, match=match) as info:
        load_betas(path)
    assert str(info.value).startswith(str(path)) and "allow_pickle" not in str(info.value)


def test_object_arrays_are_refused_unread(tmp_path):
    """An object array is pickled data: refused from its header in an .npy and an .npz."""
    betas = np.array([0.5] * 10, dtype=object)
    np.save(tmp_path / "o.npy", betas)
    np.savez(tmp_path / "o.npz", betas=betas)
    for path in (tmp_path / "o.npy", tmp_path / "o.npz"):
        with pytest.raises(
            BetasError, match=r"a pickled object array .* refuses to load for safety"
        ):
            load_betas(path)


def test_truncated_arrays(tmp_path):
    whole = _npy_bytes(np.zeros(10), tmp_path)
    for cut in (30, len(whole) - 8):  # inside the header, inside the data
        (tmp_path / "t.npy").write_bytes(whole[:cut])
        with pytest.raises(BetasError, match=r"t\.npy: a truncated or damaged \.npy file"):
            load_betas(tmp_path / "t.npy")
    np.savez(tmp_path / "z.npz", betas=np.zeros(10))
    (tmp_path / "t.npz").write_bytes((tmp_path / "z.npz").read_bytes()[:40])
    with pytest.raises(BetasError, match=r"t\.npz: a truncated or damaged \.npz file"):
        load_betas(tmp_path / "t.npz")


def test_compressed_npz_and_wrong_shape(tmp_path):
    np.savez_compressed(tmp_path / "c.npz", betas=np.ones((2, 10)))
    np.testing.assert_array_equal(load_betas(tmp_path / "c.npz"), np.ones((2, 10)))
    np.save(tmp_path / "w.npy", np.zeros((3, 4, 10)))
    with pytest.raises(BetasError, match=r"shape \(10,\) or \(N, 10\), got \(3, 4, 10\)"):
        load_betas(tmp_path / "w.npy")


def test_cli_reports_a_text_npy_as_bad_input(tmp_path, capsys):
    """``skel2mjcf --betas text.npy``: exit 2 (bad input), one honest line, nothing written."""
    from skel2mjcf.cli.main import main

    path = tmp_path / "b.npy"
    path.write_text("0 0 0 0 0 0 0 0 0 0\n")
    assert main(["--betas", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "not a NumPy .npy file" in err and "allow_pickle" not in err
    assert not (tmp_path / "out").exists()
