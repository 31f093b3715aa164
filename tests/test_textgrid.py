"""Praat TextGrid reading and writing, and per-frame phone labels."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from talkmesh.core.errors import InputError
from talkmesh.io.textgrid import Alignment, Segment, frame_labels, read_textgrid, write_textgrid

LONG_FORMAT = '''File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 1.5
tiers? <exists>
size = 3
item []:
    item [1]:
        class = "IntervalTier"
        name = "Words"
        xmin = 0
        xmax = 1.5
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.2
            text = ""
        intervals [2]:
            xmin = 0.2
            xmax = 0.9
            text = "don't"
        intervals [3]:
            xmin = 0.9
            xmax = 1.5
            text = ""
    item [2]:
        class = "TextTier"
        name = "events"
        xmin = 0
        xmax = 1.5
        points: size = 1
        points [1]:
            number = 0.5
            mark = "a ""quoted"" mark"
    item [3]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 1.5
        intervals: size = 6
        intervals [1]:
            xmin = 0
            xmax = 0.2
            text = "sil"
        intervals [2]:
            xmin = 0.2
            xmax = 0.4
            text = "D"
        intervals [3]:
            xmin = 0.4
            xmax = 0.7
            text = "OW1"
        intervals [4]:
            xmin = 0.7
            xmax = 0.8
            text = "N"
        intervals [5]:
            xmin = 0.8
            xmax = 0.9
            text = "T"
        intervals [6]:
            xmin = 0.9
            xmax = 1.5
            text = ""
'''

SHORT_FORMAT = '''File type = "ooTextFile"
Object class = "TextGrid"

0
1.5
<exists>
2
"IntervalTier"
"words"
0
1.5
2
0
0.9
"don't"
0.9
1.5
""
"IntervalTier"
"phones"
0
1.5
5
0
0.2
"D"
0.2
0.7
"OW"
0.7
0.8
"N"
0.8
0.9
"T"
0.9
1.5
""
'''


def write(tmp_path, text, encoding="utf-8"):
    path = tmp_path / "alignment.TextGrid"
    path.write_bytes(text.encode(encoding))
    return path


def test_read_long_format_drops_silence_and_stress(tmp_path):
    alignment = read_textgrid(write(tmp_path, LONG_FORMAT))
    assert alignment.duration_s == 1.5
    assert alignment.words == [Segment(0.2, 0.9, "don't")]
    assert [phone.label for phone in alignment.phones] == ["D", "OW", "N", "T"]
    assert alignment.phones[1] == Segment(0.4, 0.7, "OW")


def test_read_short_format(tmp_path):
    alignment = read_textgrid(write(tmp_path, SHORT_FORMAT))
    assert alignment.words == [Segment(0.0, 0.9, "don't")]
    assert [phone.label for phone in alignment.phones] == ["D", "OW", "N", "T"]


def test_read_utf16_file_as_praat_writes_it(tmp_path):
    alignment = read_textgrid(write(tmp_path, LONG_FORMAT.replace("don't", "café"), encoding="utf-16"))
    assert alignment.words[0].label == "café"


def test_write_then_read_round_trips_exactly(tmp_path):
    alignment = Alignment(words=[Segment(0.1, 0.45, 'say "hi"'), Segment(0.5, 0.8, "café")],
                          phones=[Segment(0.1, 0.2, "S"), Segment(0.2, 0.45, "EY"), Segment(0.5, 0.8, "K")],
                          duration_s=0.9)
    path = tmp_path / "out.TextGrid"
    write_textgrid(path, alignment)
    assert read_textgrid(path) == alignment
    text = path.read_text(encoding="utf-8")
    assert text.startswith('File type = "ooTextFile"\nObject class = "TextGrid"\n')
    assert 'text = ""' in text  # silence between and around words is an empty interval
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_write_rejects_overlapping_segments(tmp_path):
    alignment = Alignment(words=[Segment(0.0, 0.5, "a"), Segment(0.4, 0.8, "b")], phones=[], duration_s=1.0)
    with pytest.raises(ValueError):
        write_textgrid(tmp_path / "bad.TextGrid", alignment)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("change, problem", [
    (("intervals: size = 6", "intervals: size = 7"), "the file ends"),
    (('name = "phones"', 'name = "segments"'), 'no interval tier named "phones"'),
    (("xmax = 0.4", "xmax = 0.1"), "ends before it starts"),
    (("            xmin = 0.7", "            xmin = 0.3"), "starts before the previous interval ends"),
    (('Object class = "TextGrid"', 'Object class = "Pitch"'), "not a text TextGrid"),
    (("xmax = 0.4", "xmax = 0.4 $"), f"line {LONG_FORMAT.splitlines().index('            xmax = 0.4') + 1}: "
                                          'unexpected text "$"'),
    (("intervals: size = 6", "intervals: size = 6.5"), "is 6.5, not a count"),
])
def test_malformed_textgrid_names_file_and_problem(tmp_path, change, problem):
    path = write(tmp_path, LONG_FORMAT.replace(*change, 1))
    with pytest.raises(InputError) as error:
        read_textgrid(path)
    assert str(path) in str(error.value)
    assert problem in str(error.value)
    assert error.value.fix


def test_interval_outside_grid_is_an_error(tmp_path):
    path = write(tmp_path, SHORT_FORMAT.replace("0.9\n1.5\n\"\"\n\"IntervalTier\"", "0.9\n1.7\n\"\"\n\"IntervalTier\""))
    with pytest.raises(InputError, match="outside the grid"):
        read_textgrid(path)


def test_non_utf8_textgrid_is_an_error(tmp_path):
    path = write(tmp_path, LONG_FORMAT.replace("don't", "café"), encoding="latin-1")
    with pytest.raises(InputError, match="line 22: is not valid UTF-8"):
        read_textgrid(path)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(InputError, match="cannot be read"):
        read_textgrid(tmp_path / "missing.TextGrid")


@settings(max_examples=300, deadline=None)
@given(st.one_of(
    st.binary(max_size=400),
    st.text(alphabet=st.sampled_from(list('0123456789.-e"<>[]=: \n!abcxistzIntervalTier')), max_size=400),
    st.integers(0, len(LONG_FORMAT)).flatmap(
        lambda cut: st.text(max_size=20).map(lambda insert: LONG_FORMAT[:cut] + insert + LONG_FORMAT[cut:])),
    st.integers(0, len(SHORT_FORMAT)).map(lambda cut: SHORT_FORMAT[:cut]),
))
def test_reader_fuzz_raises_only_input_error(tmp_path_factory, content):
    path = tmp_path_factory.mktemp("fuzz") / "fuzz.TextGrid"
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    try:
        alignment = read_textgrid(path)
    except InputError as error:
        assert str(path) in str(error)
        return
    for tier in (alignment.words, alignment.phones):
        assert all(segment.start_s <= segment.end_s <= alignment.duration_s + 1e-6 for segment in tier)


segment_times = st.lists(st.floats(0, 100, allow_nan=False), min_size=0, max_size=30).map(sorted)


@settings(max_examples=100, deadline=None)
@given(segment_times, st.lists(st.sampled_from(["AH", "K", "word", 'q"uote', "ünï", "two words"]), max_size=30))
def test_write_read_round_trip_property(tmp_path_factory, times, labels):
    pairs = list(zip(times[0::2], times[1::2]))
    segments = [Segment(start, end, label) for (start, end), label in zip(pairs, labels)]
    alignment = Alignment(words=segments, phones=segments, duration_s=(times[-1] if times else 0.0) + 0.5)
    path = tmp_path_factory.mktemp("roundtrip") / "a.TextGrid"
    write_textgrid(path, alignment)
    again = read_textgrid(path)
    assert again.duration_s == alignment.duration_s
    assert again.words == segments
    assert again.phones == segments


def test_frame_labels_sample_each_frame_at_its_start_time():
    alignment = Alignment(words=[Segment(0.1, 0.3, "hi")],
                          phones=[Segment(0.1, 0.2, "HH"), Segment(0.2, 0.3, "AY")], duration_s=0.5)
    # 10 fps: frames at 0.0, 0.1, ... 0.4 s; a boundary time belongs to the segment that starts there.
    assert frame_labels(alignment, fps=10, frame_count=5) == ["SIL", "HH", "AY", "SIL", "SIL"]
    assert frame_labels(alignment, fps=29.97, frame_count=0) == []
    with pytest.raises(ValueError):
        frame_labels(alignment, fps=0, frame_count=3)
