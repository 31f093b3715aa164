"""Sentences for the demo corpus, written for this project to cover English phonemes and lip shapes.

Every ARPAbet phone appears several times across the list, with bilabials (p b m), labiodentals (f v),
rounded vowels (uw ow w) and spread vowels (iy ey) often enough for the mouth model to learn each shape.
The held-out sentences come from the end of the list and are never part of the corpus.
"""

SENTENCES = (
    "Bob bought a big brown map before the boat moved off.",
    "Five vivid violets faded very fast in the heavy frost.",
    "We watched the wet wool wave in the quiet wind.",
    "She should share the fresh fish with the shy children.",
    "The judge enjoyed a huge orange in the garage.",
    "Thirty thin thieves thought they thanked the mother.",
    "Please keep the cheap green peas in a deep bowl.",
    "Cool blue shoes move smoothly through the room.",
    "Old Joe rode home slowly over the snowy road.",
    "A young boy found a toy coin under the oily soil.",
    "Measure the pleasure of leisure in the beige room.",
    "The sailor may take a day away in the gray rain.",
    "My bright kite flies high in the white sky tonight.",
    "How now, brown cow, shout loud about the town.",
    "Hurry, her early bird heard the first word.",
    "Look at the good book the cook put by the wood.",
    "Sing a long song along the winding spring.",
    "Tim and Pam ate ham and jam at the camp.",
    "Every evening Eve reads me a sweet dream.",
    "Mother made warm bread and butter for the family.",
    "Zebras zigzag past the buzzing bees at noon.",
    "The rubber ball bounced above the pebble path.",
    "Van drivers often leave the valley after five.",
    "Which witch watched the white whale swim away?",
    "Put the purple paper on top of the maple box.",
    "Lucy loves lilies, lemons and yellow lamps.",
    "The chef chose a cheese and a peach for lunch.",
    "Mike met Bob by the mill on a misty morning.",
    "Few people view the huge statue in the museum.",
    "Father fetched the fine feathers from the farm.",
    "Our house is out on the south side of the mountain.",
    "Ruth threw the rope through the narrow window.",
    "A happy puppy played by the pool in the park.",
    "The moon will bloom over the moor in June.",
    "Give me the vase of lovely violets, Vivian.",
    "Pat bumped the bumper of the parked van.",
    "We may move the heavy boxes by Monday.",
    "Both brothers bathe in the warm river.",
    "The weather will be better by the weekend.",
    "Peter fixed five bikes before the match began.",
    "A bee buzzed above the blossom by my window.",
    "Mary keeps a map of the old harbour in her bag.",
)

HELD_OUT_COUNT_MAX = 8


def corpus_and_held_out(held_out_count):
    """Split the list: (corpus sentences, held-out sentences); the held-out ones come from the end."""
    if not 1 <= held_out_count <= HELD_OUT_COUNT_MAX:
        raise ValueError(f"held_out_count must be 1..{HELD_OUT_COUNT_MAX}, got {held_out_count}")
    return SENTENCES[:-held_out_count], SENTENCES[-held_out_count:]
