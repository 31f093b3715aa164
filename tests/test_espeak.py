"""espeak-ng synthesis, timing and the espeak -> ARPAbet table."""
import numpy as np
import pytest

from talkmesh.corpus import espeak

ARPABET = set("AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH UH UW V W Y "
              "Z ZH".split())

PARAGRAPH = (
    "The quick brown fox jumps over the lazy dog. Pack my box with five dozen liquor jugs! How vexingly quick "
    "daft zebras jump; sphinx of black quartz, judge my vow. Jackdaws love my big sphinx of quartz. The five "
    "boxing wizards jump quickly. Waltz, bad nymph, for quick jigs vex. Glib jocks quiz nymph to vex dwarf. "
    "Our father's hour of fire: poor tourists near the square were sure the pure cure was here, in Bach's loch. "
    "Button, cotton, bottle, little, national, serious period, hurry, mirror, orange, thought, cloth, bath, "
    "water, better, wanted, happy, roses, measure, vision, genre, church, choir, onion, yacht, thigh, this, sing, "
    "1984 and $42.50 on 3/4 of the U.S.A.'s Dr. Smith's well-known don't-stop items, e.g. NASA and the BBC. "
    "Usually, the azure treasure's beige rouge boys annoy Joy; owls howl, cows bow, and ewes queue at dawn."
)


def test_synthesis_gives_audio_with_monotonic_gapless_phonemes():
    utterance = espeak.synthesize("The quick brown fox, jumps over the lazy dog.")
    assert utterance.sample_rate == 22050
    assert utterance.audio.dtype == np.float32 and utterance.audio.ndim == 1
    assert np.abs(utterance.audio).max() <= 1.0 and np.abs(utterance.audio).max() > 0.3
    starts = np.array([start for start, _, _ in utterance.phonemes])
    ends = np.array([end for _, end, _ in utterance.phonemes])
    assert starts[0] == 0 and np.all(ends > starts)
    np.testing.assert_allclose(starts[1:], ends[:-1])                  # each phoneme ends where the next begins
    assert ends[-1] == pytest.approx(utterance.duration_s)             # the audio ends with the last phoneme
    assert utterance.phonemes[-1][2] == "_:"                           # the final pause is a silence phoneme
    assert 2.5 < utterance.duration_s < 4.0


def test_pauses_are_silent_and_vowels_are_not():
    utterance = espeak.synthesize("Hello there, how are you today?")
    rate = utterance.sample_rate

    def rms(start, end):
        return float(np.sqrt(np.mean(utterance.audio[int(start * rate):int(end * rate)] ** 2)))

    pauses = [rms(start, end) for start, end, name in utterance.phonemes if name.startswith("_")]
    vowels = [rms(start, end) for start, end, name in utterance.phonemes
              if espeak.to_arpabet(name) in {"AH", "EH", "OW", "AW", "EY", "UW", "AA"}]
    assert len(pauses) >= 2 and max(pauses) < 1e-3                    # the comma and the final pause
    assert np.median(vowels) > 0.05


def test_words_match_the_text_and_span_their_phonemes():
    text = "Please call Stella, and ask her to bring these things with her from the store."
    utterance = espeak.synthesize(text)
    expected = [token.strip(",.") for token in text.split()]
    assert [word for _, _, word in utterance.words] == expected
    phoneme_bounds = {round(t, 6) for start, end, _ in utterance.phonemes for t in (start, end)}
    previous_end = 0.0
    for start, end, _ in utterance.words:
        assert previous_end <= start < end
        assert round(start, 6) in phoneme_bounds and round(end, 6) in phoneme_bounds
        previous_end = end


def test_joined_function_words_are_split_back():
    words = [word for _, _, word in espeak.synthesize("Of the people, in the end, on the hill.").words]
    assert words == ["Of", "the", "people", "in", "the", "end", "on", "the", "hill"]


def test_rate_and_pitch_change_the_speech():
    slow = espeak.synthesize("one two three four five", rate_wpm=120)
    fast = espeak.synthesize("one two three four five", rate_wpm=300, pitch=90)
    assert fast.duration_s < 0.6 * slow.duration_s
    assert slow.audio[len(slow.audio) // 2:].std() > 0.01


def test_unknown_voice_is_an_input_error():
    with pytest.raises(espeak.InputError, match="not an espeak-ng voice"):
        espeak.synthesize("hello", voice="no-such-voice")


def test_every_phoneme_of_a_varied_paragraph_maps_to_arpabet():
    utterance = espeak.synthesize(PARAGRAPH)
    mnemonics = {name for _, _, name in utterance.phonemes}
    mnemonics |= {name for word in PARAGRAPH.split() for name in espeak._phoneme_mnemonics(word)}
    assert len(mnemonics) > 60
    for mnemonic in mnemonics:
        phones = espeak.to_arpabet(mnemonic).split()  # raises KeyError for a missing table entry
        assert set(phones) <= ARPABET | {"SIL"}, mnemonic
    phones = {phone for _, _, phone in utterance.arpabet()}
    assert phones == ARPABET | {"SIL"}  # and the paragraph exercises the whole set


def test_to_arpabet_handles_diphthongs_stress_length_and_pauses():
    assert espeak.to_arpabet("'aI") == "AY"
    assert espeak.to_arpabet(",eI") == "EY"
    assert espeak.to_arpabet("3:") == "ER"
    assert espeak.to_arpabet("'oU") == "OW"
    assert espeak.to_arpabet("A@") == "AA R"
    assert espeak.to_arpabet("@L") == "AH L"
    assert espeak.to_arpabet("_:") == "SIL" and espeak.to_arpabet("_") == "SIL"
    with pytest.raises(KeyError, match="no ARPAbet mapping"):
        espeak.to_arpabet("Q^")


def test_arpabet_tiles_the_utterance():
    utterance = espeak.synthesize("Fire in the tower.")
    phones = utterance.arpabet()
    assert phones[0][0] == 0 and phones[-1][1] == pytest.approx(utterance.duration_s)
    np.testing.assert_allclose([start for start, _, _ in phones[1:]], [end for _, end, _ in phones[:-1]])
    sequence = " ".join(phone for _, _, phone in phones)
    assert "F AY ER" in sequence and "T AW ER" in sequence


@pytest.mark.parametrize("word, expected", [
    ("talkmesh", ["T", "AO", "K", "M", "EH", "SH"]),
    ("blorptastic", ["B", "L", "AO", "R", "P", "T", "EY", "S", "T", "IH", "K"]),
    ("serious", ["S", "IH", "R", "IY", "AH", "S"]),
])
def test_phonemize_out_of_vocabulary_words(word, expected):
    assert espeak.phonemize_arpabet(word) == expected


def test_synthesis_after_many_phonemizations_keeps_its_first_word():
    for _ in range(30):  # espeak drops the next synthesis's first events after 25 of these, unless flushed
        espeak.phonemize_arpabet("hello")
    utterance = espeak.synthesize("Fire in the tower.")
    assert [word for _, _, word in utterance.words] == ["Fire", "in", "the", "tower"]
    assert utterance.phonemes[1][2] == "f"
