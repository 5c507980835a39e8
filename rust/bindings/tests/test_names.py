"""Output names made from file-derived text (flakelab.names): the rules, one by one, and the
batch's collisions. Pure Python, no native code."""

import os

import pytest

from flakelab.names import LIMIT, Names, excerpt, inside, safe_name

HOSTILE = ["..", ".", "/etc/x", "C:\\x", "con", "x" * 300, "a\0b", "a\nb", "🎨", "", "   ", "../../x", "-rf", "nul.txt"]


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_names_give_one_plain_component(text):
    name = safe_name(text)
    assert name and name not in (".", "..")
    assert "/" not in name and "\\" not in name and ":" not in name
    assert not any(ord(c) < 32 or ord(c) == 127 for c in name)
    assert not name.startswith((".", "-")) and not name.endswith((".", " "))
    assert len(name.encode("utf-8")) <= LIMIT
    assert name.split(".")[0].upper() not in {"CON", "PRN", "AUX", "NUL"} | {f"{d}{k}" for d in ("COM", "LPT") for k in range(10)}
    assert os.path.basename(name) == name and os.path.normpath(name) == name


@pytest.mark.parametrize("text,want", [
    ("blue-metallic", "blue-metallic"),
    ("Flakelab gold metallic", "Flakelab_gold_metallic"),
    ("..", "paint"),
    ("/etc/x", "etc_x"),
    ("C:\\x", "C_x"),
    ("con", "con_"),
    ("CON", "CON_"),
    ("Lpt1", "Lpt1_"),
    ("aux.tar.gz", "aux_.tar.gz"),
    ("com10", "com10"),
    ("console", "console"),
    ("a\0b", "a_b"),
    ("a\nb", "a_b"),
    ("Métallisé", "Métallisé"),
    ("🎨 paint", "🎨_paint"),
    ("🎨", "🎨"),
    ("a\u202eb", "ab"),           # a bidirectional override is dropped
    ("．．／ｘ", "x"),            # fullwidth dots and slash: normalised, then made safe
    ("-rf", "rf"),
    ("  spaced  ", "spaced"),
    ("x\ud800y", "x_y"),          # a lone surrogate (JSON allows "\ud800")
])
def test_names(text, want):
    assert safe_name(text) == want


def test_the_fallback_when_nothing_is_left():
    assert safe_name("///", fallback="measurement") == "measurement"
    assert safe_name("") == "paint"


def test_long_names_are_cut_on_a_character_boundary_with_a_hash():
    a, b = "é" * 300, "é" * 299 + "e"
    na, nb = safe_name(a), safe_name(b)
    assert na != nb
    for n in (na, nb):
        assert len(n.encode("utf-8")) <= LIMIT
        n.encode("utf-8").decode("utf-8")  # whole characters
        assert n.startswith("é" * 40) and len(n.rsplit("-", 1)[1]) == 8
    assert safe_name("x" * LIMIT) == "x" * LIMIT  # at the limit: not cut
    assert safe_name("😀" * 100).count("😀") == (LIMIT - 9) // 4
    assert safe_name(a) == na  # deterministic


def test_a_batch_makes_names_unique_and_says_so():
    names = Names()
    first, note = names.take("gold")
    assert (first, note) == ("gold", None)
    second, note = names.take("Gold")
    assert second == "Gold-2" and "taken" in note and "'Gold'" in note
    third, _ = names.take("gold")
    assert third == "gold-3"
    dots, note = names.take("..")
    assert dots == "paint" and "'..'" in note
    again, _ = names.take("/")
    assert again == "paint-2"
    long1, _ = names.take("y" * 300)
    long2, _ = names.take("y" * 300)
    assert long2.endswith("-2") and len(long2.encode()) <= LIMIT and long1 != long2


def test_excerpt_is_short_and_escaped():
    assert excerpt("abc") == "'abc'"
    assert excerpt("a\nb\0") == "'a\\nb\\x00'"
    long = excerpt("7" * 10_000_000)
    assert len(long) < 80 and long.endswith("… (10000000 characters)")


def test_inside_refuses_what_escapes_the_folder(tmp_path):
    assert inside(str(tmp_path), "a", "b.png") == os.path.join(str(tmp_path), "a", "b.png")
    for bad in ("..", "../x", "/etc/x", ""):
        with pytest.raises(ValueError, match="outside the output folder"):
            inside(str(tmp_path / "out"), bad)
    (tmp_path / "out").mkdir()
    os.symlink(str(tmp_path), str(tmp_path / "out" / "link"))
    with pytest.raises(ValueError, match="outside"):
        inside(str(tmp_path / "out"), "link", "x.png")
