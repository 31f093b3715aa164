# A real speaker: GRID speaker s1 (Cooke, Barker, Cunningham, Shao 2006, CC BY 4.0), from the shared data.
# Run from the repository's root, with the data at ../shared/data (see its README):
#   snakemake --configfile presets/grid_s1.yaml --cores 2
# Training: the 100 clips at positions 0, 1, 5, 6, 10, 11, ... of the 250 sorted by name (300 s, 7,500 frames; two
# grey from their first frame, bbizzn and sran9s, are skipped), each with its .align word timing (the words to
# align, a known alignment for results/metrics/align.json, and what his phone models for aligning the test
# sentences are learnt from: align.corpus_speaker). The 100 at positions 3 and 4 modulo 5 are in neither training
# nor test: the speaker aligner's settings were chosen on them.
# Test sentences: the 5 clips at positions 2, 52, 102, 152, 202, never in training: their audio and words as
# utterances (the speech path; their words from their .align files, whose timing only measures the alignment),
# their video as drive videos of the same name (tracking and MeshIK on his real face), and
# results/metrics/real_speaker.json measures the one against the other.
# Example meshes: the ICT Face Model's neutral and 57 expressions (MIT licence), whole (26,719 vertices);
# its feature vertices come from its iBUG-68 list (vertex_indices.json beside the neutral).

corpus:
  video:
    - ../shared/data/video/grid_s1/video/bbaf3s.mpg
    - ../shared/data/video/grid_s1/video/bbal7s.mpg
    - ../shared/data/video/grid_s1/video/bbbm2p.mpg
    - ../shared/data/video/grid_s1/video/bbbs5s.mpg
    - ../shared/data/video/grid_s1/video/bbir9a.mpg
    - ../shared/data/video/grid_s1/video/bbizzn.mpg
    - ../shared/data/video/grid_s1/video/bgaa9a.mpg
    - ../shared/data/video/grid_s1/video/bgahzn.mpg
    - ../shared/data/video/grid_s1/video/bgbh7a.mpg
    - ../shared/data/video/grid_s1/video/bgbozp.mpg
    - ../shared/data/video/grid_s1/video/bginzn.mpg
    - ../shared/data/video/grid_s1/video/bgit7a.mpg
    - ../shared/data/video/grid_s1/video/bgwu9a.mpg
    - ../shared/data/video/grid_s1/video/bragzp.mpg
    - ../shared/data/video/grid_s1/video/brbm7s.mpg
    - ../shared/data/video/grid_s1/video/brbt2p.mpg
    - ../shared/data/video/grid_s1/video/briz7s.mpg
    - ../shared/data/video/grid_s1/video/brwa3s.mpg
    - ../shared/data/video/grid_s1/video/bwaa2p.mpg
    - ../shared/data/video/grid_s1/video/bwag5s.mpg
    - ../shared/data/video/grid_s1/video/bwbg9s.mpg
    - ../shared/data/video/grid_s1/video/bwbn3s.mpg
    - ../shared/data/video/grid_s1/video/bwis9s.mpg
    - ../shared/data/video/grid_s1/video/bwwa9s.mpg
    - ../shared/data/video/grid_s1/video/lbad7s.mpg
    - ../shared/data/video/grid_s1/video/lbak2p.mpg
    - ../shared/data/video/grid_s1/video/lbbk5s.mpg
    - ../shared/data/video/grid_s1/video/lbbq9s.mpg
    - ../shared/data/video/grid_s1/video/lbiq2p.mpg
    - ../shared/data/video/grid_s1/video/lbix5s.mpg
    - ../shared/data/video/grid_s1/video/lbwy7s.mpg
    - ../shared/data/video/grid_s1/video/lgaf5s.mpg
    - ../shared/data/video/grid_s1/video/lgbf9s.mpg
    - ../shared/data/video/grid_s1/video/lgbm3s.mpg
    - ../shared/data/video/grid_s1/video/lgir9s.mpg
    - ../shared/data/video/grid_s1/video/lgiz3s.mpg
    - ../shared/data/video/grid_s1/video/lgwtzn.mpg
    - ../shared/data/video/grid_s1/video/lrae5a.mpg
    - ../shared/data/video/grid_s1/video/lrbe9a.mpg
    - ../shared/data/video/grid_s1/video/lrblzn.mpg
    - ../shared/data/video/grid_s1/video/lrik5a.mpg
    - ../shared/data/video/grid_s1/video/lriq9a.mpg
    - ../shared/data/video/grid_s1/video/lrwszp.mpg
    - ../shared/data/video/grid_s1/video/lrwz5a.mpg
    - ../shared/data/video/grid_s1/video/lwazzn.mpg
    - ../shared/data/video/grid_s1/video/lwbf5a.mpg
    - ../shared/data/video/grid_s1/video/lwie7a.mpg
    - ../shared/data/video/grid_s1/video/lwilzp.mpg
    - ../shared/data/video/grid_s1/video/lwwmzn.mpg
    - ../shared/data/video/grid_s1/video/lwws7a.mpg
    - ../shared/data/video/grid_s1/video/pbav3s.mpg
    - ../shared/data/video/grid_s1/video/pbbc5s.mpg
    - ../shared/data/video/grid_s1/video/pbib7s.mpg
    - ../shared/data/video/grid_s1/video/pbii2p.mpg
    - ../shared/data/video/grid_s1/video/pbwj3s.mpg
    - ../shared/data/video/grid_s1/video/pbwp7s.mpg
    - ../shared/data/video/grid_s1/video/pgaq7s.mpg
    - ../shared/data/video/grid_s1/video/pgay2p.mpg
    - ../shared/data/video/grid_s1/video/pgby5s.mpg
    - ../shared/data/video/grid_s1/video/pgid5s.mpg
    - ../shared/data/video/grid_s1/video/pgwe7s.mpg
    - ../shared/data/video/grid_s1/video/pgwl2p.mpg
    - ../shared/data/video/grid_s1/video/praj2p.mpg
    - ../shared/data/video/grid_s1/video/prap5s.mpg
    - ../shared/data/video/grid_s1/video/prbp9s.mpg
    - ../shared/data/video/grid_s1/video/prbx3s.mpg
    - ../shared/data/video/grid_s1/video/priv5s.mpg
    - ../shared/data/video/grid_s1/video/prwd5s.mpg
    - ../shared/data/video/grid_s1/video/pwad3s.mpg
    - ../shared/data/video/grid_s1/video/pwaj7s.mpg
    - ../shared/data/video/grid_s1/video/pwbk2p.mpg
    - ../shared/data/video/grid_s1/video/pwbq5s.mpg
    - ../shared/data/video/grid_s1/video/pwip7s.mpg
    - ../shared/data/video/grid_s1/video/pwix2p.mpg
    - ../shared/data/video/grid_s1/video/pwwy3s.mpg
    - ../shared/data/video/grid_s1/video/sbaa5s.mpg
    - ../shared/data/video/grid_s1/video/sbba9s.mpg
    - ../shared/data/video/grid_s1/video/sbbh3s.mpg
    - ../shared/data/video/grid_s1/video/sbig5s.mpg
    - ../shared/data/video/grid_s1/video/sbim9s.mpg
    - ../shared/data/video/grid_s1/video/sbwo2p.mpg
    - ../shared/data/video/grid_s1/video/sbwu5s.mpg
    - ../shared/data/video/grid_s1/video/sgav5s.mpg
    - ../shared/data/video/grid_s1/video/sgbc7s.mpg
    - ../shared/data/video/grid_s1/video/sgib9s.mpg
    - ../shared/data/video/grid_s1/video/sgii3s.mpg
    - ../shared/data/video/grid_s1/video/sgwj5s.mpg
    - ../shared/data/video/grid_s1/video/sgwp9s.mpg
    - ../shared/data/video/grid_s1/video/sran9s.mpg
    - ../shared/data/video/grid_s1/video/srau3s.mpg
    - ../shared/data/video/grid_s1/video/srbu7s.mpg
    - ../shared/data/video/grid_s1/video/sria7s.mpg
    - ../shared/data/video/grid_s1/video/srwb9s.mpg
    - ../shared/data/video/grid_s1/video/srwi3s.mpg
    - ../shared/data/video/grid_s1/video/swai2p.mpg
    - ../shared/data/video/grid_s1/video/swao5s.mpg
    - ../shared/data/video/grid_s1/video/swbo9s.mpg
    - ../shared/data/video/grid_s1/video/swbv3s.mpg
    - ../shared/data/video/grid_s1/video/swiu5s.mpg
    - ../shared/data/video/grid_s1/video/swwc5s.mpg
  transcript: ../shared/data/video/grid_s1/align

align:
  corpus_speaker: true  # the test sentences are his: aligned with his phone models, learnt from the training takes

meshes:
  examples:
    - ../shared/data/meshes/ict-facekit/generic_neutral_mesh.obj
    - ../shared/data/meshes/ict-facekit/expressions/PupilDilate_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/PupilDilate_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/browDown_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/browDown_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/browInnerUp_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/browInnerUp_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/browOuterUp_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/browOuterUp_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekPuff_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekPuff_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekRaiser_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekRaiser_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekSquint_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/cheekSquint_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeBlink_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeBlink_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookDown_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookDown_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookIn_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookIn_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookOut_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookOut_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookUp_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeLookUp_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeSquint_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeSquint_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeWide_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/eyeWide_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/jawForward.obj
    - ../shared/data/meshes/ict-facekit/expressions/jawLeft.obj
    - ../shared/data/meshes/ict-facekit/expressions/jawOpen.obj
    - ../shared/data/meshes/ict-facekit/expressions/jawRight.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthClose.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthDimple_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthDimple_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthFrown_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthFrown_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthFunnel.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthLeft.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthLowerDown_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthLowerDown_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthPress_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthPress_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthPucker.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthRight.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthRollLower.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthRollUpper.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthShrugLower.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthShrugUpper.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthSmile_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthSmile_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthStretch_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthStretch_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthUpperUp_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/mouthUpperUp_R.obj
    - ../shared/data/meshes/ict-facekit/expressions/noseSneer_L.obj
    - ../shared/data/meshes/ict-facekit/expressions/noseSneer_R.obj
  reference: generic_neutral_mesh
  simplify_to: null  # all 26,719 vertices: at 3,200 the lips were faceted and spiked, and MeshIK on the full mesh
                     # takes a minute more over the whole preset

meshik:
  drive:  # his 360x288 video: firm handles, with the outer lip corners, so that the lips round and spread with his
    # (20 of the training takes solved as drive videos, the meshes' lips against the detector's on his video: opening
    # correlation 0.926 -> 0.940 and mouth width 0.559 -> 0.651, against the default's soft handles without corners)
    constraint_weight: 3
    point_weights: {lip_inner_right_corner: 0, lip_inner_left_corner: 0,  # where the lips meet, out of sight
                    lip_outer_right_corner: 1, lip_outer_left_corner: 1}
  corpus:  # his corpus animation stays firm (his 20 validation takes, the speech meshes' opening against his, without
    # the hold: 0.825 at 30, 0.819 at 3, 0.814 at the default 0.3; mouth width 0.633, 0.643, 0.643)
    constraint_weight: 30
  speech_trajectory:  # the speech meshes hold the corpus animation's closed lips at /p b m/, as the mouth does: on
    # his 20 validation takes, of the 25 closures his lips make, the meshes close 25 held, 18 not; their opening
    # against his 0.831 against 0.823, their mouth width 0.582 against 0.627 (the held pose has his mean closed width)
    hold_closed_lips: true
    # not the corrected dominance model: his corpus test sentences prefer it by a hair (0.655 against the phone
    # window's 0.660), his 19 validation takes do not (the speech meshes' opening against his 0.821 against 0.828;
    # width 0.622 against 0.585), so the phone window stays his
    model: [phonemes, phone_window, dominance]

stabilize:
  size: [360, 288]   # GRID's own frame size: 5:4, not the default 4:3

mmm:
  # the phone window's regression under-articulates his mouth (its MMM parameters spread a third as far as his
  # analysed frames): on his 20 validation takes (positions 3 modulo 10, in neither training nor test) the
  # synthesized mouth's opening against his, by the detector, 0.779 as predicted, 0.791 at 1.3, 0.794 at 1.6, 0.794
  # at 2; mouth PSNR 23.18, -, 23.13, 22.97 dB; closures 25 of 25 at each
  articulation: 1.6

utterances:
  bbas2p: {audio: ../shared/data/video/grid_s1/video/bbas2p.mpg, transcript: ../shared/data/video/grid_s1/align/bbas2p.align}
  bwbt7s: {audio: ../shared/data/video/grid_s1/video/bwbt7s.mpg, transcript: ../shared/data/video/grid_s1/align/bwbt7s.align}
  lriyzn: {audio: ../shared/data/video/grid_s1/video/lriyzn.mpg, transcript: ../shared/data/video/grid_s1/align/lriyzn.align}
  pgwr5s: {audio: ../shared/data/video/grid_s1/video/pgwr5s.mpg, transcript: ../shared/data/video/grid_s1/align/pgwr5s.align}
  sgac3s: {audio: ../shared/data/video/grid_s1/video/sgac3s.mpg, transcript: ../shared/data/video/grid_s1/align/sgac3s.align}

drive:
  bbas2p: {video: ../shared/data/video/grid_s1/video/bbas2p.mpg, points: null}
  bwbt7s: {video: ../shared/data/video/grid_s1/video/bwbt7s.mpg, points: null}
  lriyzn: {video: ../shared/data/video/grid_s1/video/lriyzn.mpg, points: null}
  pgwr5s: {video: ../shared/data/video/grid_s1/video/pgwr5s.mpg, points: null}
  sgac3s: {video: ../shared/data/video/grid_s1/video/sgac3s.mpg, points: null}
