# talkmesh configuration. The defaults run the embedded demo: no data of your own is needed.
# Override with --configfile my.yaml or --config key=value. Validated against workflow/schemas/config.schema.yaml.

corpus:
  video: null        # the training talking-face video; or many takes: a folder of videos, a glob or a list; null builds the demo corpus
  transcript: null   # its text (one sentence per line), a Praat TextGrid or a GRID .align word timing; for many takes: null (a <clip>.txt, .TextGrid or .align beside each clip), a folder or glob of them, or a .txt with one line per clip

align:
  corpus_speaker: false  # true: the utterances are spoken by the corpus's speaker; align them with HMMs of his phones, trained on the corpus takes' known word timing (.align or .TextGrid transcripts). GRID s1, 100 takes of his outside the preset: word boundaries within 40 ms 84.3 -> 93.5 %; his 5 test sentences 90 -> 92 %. Another voice aligns worse with them (the studio's: 94-100 -> 50-78 %)

meshes:
  examples: null          # folder, glob or list of OBJ/PLY example meshes of one connectivity; null uses the demo rig
  reference: null         # which example is neutral (file stem); null: "neutral"
  feature_vertices: null  # JSON with the 48 vertex ids in tracking-point order; null: feature_vertices.json, else vertex_indices.json (iBUG-68 idx_to_landmark_verts) beside the meshes, else found on a frontal render of the neutral mesh
  simplify_to: null       # decimate all examples to this many vertices, keeping one connectivity

tracking:
  points: null       # the 48 points on the corpus reference frame; null: the demo's, or on a corpus of your own found by the face detector
  corrections: {}    # keyframe corrections per video name: {name: {frame: [[x, y] x 48]}}
  field_of_view_deg: auto  # horizontal field of view of the drive videos' camera, degrees; auto: estimated from the rigid points when the mesh is the filmed face, else an affine camera; null: affine camera

meshik:
  space: linear      # feature space of the example meshes: linear (better on held-out data, see benchmarks/meshik_loo.py) or nonlinear
  speech_from: corpus_animation  # speech meshes: corpus_animation (the corpus video tracked and solved like a drive video, a speech model trained on its example weights: demo held-out lip error 0.86 %, against 1.31 % when last measured) or face_video (MeshIK on the points tracked through the synthesized face video, as in the paper)
  speech_trajectory: {means_pull: 3, closure_weight: 3, hold_closure_variances: false, hold_closed_lips: false, model: [phonemes, phone_window, dominance, dominance_window]}  # the speech model of the corpus animation's example weights takes mmm.trajectory, then these: its closed lips not held at /p b m/ (demo: held-out lip error over the better baseline 0.541 not held, 0.659 held; its corpus test sentences 0.350 against 0.376); its targets refitted through the smoother (demo held-out lip error 0.84 % against 0.90 % with the sample means, at 7923c18); the closure settings the mouth's had before (with the mouth's, weight 6 and held: corpus test lip error 1.337 against 1.326 %, mean over studio seeds 1-5 at 45 s, seed 1 at 90 s and the demo); of the four models, the one nearest its own corpus's test sentences: the dominance model's coarticulation (talkmesh/mmm/dominance.py) won on every studio cell (held-out speech lip error over the better baseline: seed 0 0.734 -> 0.541, seeds 1-5 at 45 s 0.762-0.935 -> 0.522-0.777), the phone window on GRID s1; the dominance model with a phone-and-audio window fitted to what it leaves (dominance_window, talkmesh/mmm/phone_window.py) is nearer on studio seeds 0, 2 and 4 at 90 s (held-out: 0.559 -> 0.535, 0.614 -> 0.585, 0.615 -> 0.590)
  constraint_weight: 0.01  # soft handles, so tracking noise is not forced onto the mesh; null makes them hard
  weight_bounds: null      # [lower, upper] on the example weights (blendshape sets: [0, 1]); null: unbounded
  depth: blend       # with x,y targets only, depth comes from the example blend ("blend") or is left "free"
  smoothing: 0.0     # temporal smoothing of the example weights, 0 (none) to 1
  point_weights:     # {feature point name: factor} on that handle's constraint_weight; 0 frees the point. Speech:
    # the synthesized face's jaw and cheeks are the still corpus head around the pasted mouth, and the inner corners
    # are out of sight (corpus test+tune sentences: end-to-end lip error 1.584 -> 1.522 %)
    {right_cheek: 0, right_jaw_upper: 0, right_jaw: 0, right_chin: 0, chin: 0, left_chin: 0, left_jaw: 0,
     left_jaw_upper: 0, left_cheek: 0, lip_inner_right_corner: 0, lip_inner_left_corner: 0}
  drive:             # drive videos (a filmed face) override the settings above; synthesized speech keeps them
    constraint_weight: 0.5   # chosen on the studio's truth; on GRID s1's real 360x288 video 3 with the outer corners was better (presets/grid_s1.yaml)
    weight_bounds: [0, 1]    # and no expression cancels another where the x,y targets cannot see it
    # where the lips meet, out of sight: a video cannot place them; nor the outer corners of an open mouth, mostly
    # placed by the tracker's shape prior (studio seeds 0-5, the drive settings on each corpus's frames against its
    # truth: lip error mean 0.603 -> 0.545 %, worst 0.848 -> 0.597 %; seeds 0, 3, 4 lose 0.02-0.03, seeds 1, 2, 5 gain 0.03-0.31).
    # The points off the mouth that move with it (lids, brows, nose, cheeks, jaw, chin) guide the solve at a tenth of
    # the mouth's weight, the rigid ones (eye corners, nose bridge) and the point below the lower lip in full: the
    # examples move the whole face, and a jaw point tracked on the face's outline or a brow's tracking error pulled
    # the weights away from what the lips show (studio seeds 0-5, each corpus's frames against its truth, with
    # constraint_weight 0.5 against 0.3 with every point in full: lip error mean 0.531 -> 0.478 %, lower on all six,
    # face error 0.107 -> 0.106 %)
    point_weights: &mouth_led
                   {lip_inner_right_corner: 0, lip_inner_left_corner: 0, lip_outer_right_corner: 0, lip_outer_left_corner: 0,
                    right_eye_top: 0.1, right_eye_bottom: 0.1, left_eye_top: 0.1, left_eye_bottom: 0.1,
                    right_brow_outer: 0.1, right_brow_middle: 0.1, right_brow_inner: 0.1, left_brow_inner: 0.1,
                    left_brow_middle: 0.1, left_brow_outer: 0.1, nose_tip: 0.1, nose_right_wing: 0.1, nose_left_wing: 0.1,
                    right_cheek: 0.1, right_jaw_upper: 0.1, right_jaw: 0.1, right_chin: 0.1, chin: 0.1, left_chin: 0.1,
                    left_jaw: 0.1, left_jaw_upper: 0.1, left_cheek: 0.1}
  corpus:            # the corpus video's own animation (speech_from: corpus_animation) takes the drive settings, then these
    # a little softer than a drive video's, with its outer corners, and the points off the mouth guiding at a tenth as
    # there: the speech model learnt from it (the dominance model on every studio cell) nearer the truth on each corpus's
    # own test sentences, studio seeds 0-4 (seed 0 at 90 s, the others at 45 s), speech lip error 0.785, 1.008, 1.135,
    # 0.841, 1.012 % at constraint_weight 30 with every point in full -> 0.774, 0.615, 0.703, 0.695, 0.683 % (mean
    # 0.956 -> 0.694; at 0.2: 0.707, at 0.5: 0.702, without the outer corners 0.74-0.79). Chosen when the speech model
    # was one Gaussian per phoneme, 30 had been better than a soft solve (1.205 -> 1.089 %); GRID s1 keeps 30
    # (presets/grid_s1.yaml)
    constraint_weight: 0.3
    point_weights: {<<: *mouth_led, lip_outer_right_corner: 1, lip_outer_left_corner: 1}

utterances: {}       # name: {audio: path, transcript: text-or-null}; empty uses the demo's held-out sentences
drive: {}            # name: {video: path, points: path-or-null}

stabilize:
  size: [320, 240]     # analysis size (width, height) of stabilization, flow and the MMM
  mask: null           # null: found from the face and eye cascades; or a face box [x0, y0, x1, y1] in analysis pixels
  method: dis_medium   # DIS flow preset for the correspondences: dis_medium or dis_fast
  robust: huber        # M-estimator of the homography fit: huber, tukey or null
  max_iterations: 3    # flow-and-fit rounds per frame

flow:
  method: dis_medium   # dense flow from the reference mouth image: dis_medium, dis_fast, farneback, deepflow
  chunks: 4            # parallel jobs over the corpus frames

mmm:
  prototypes: 46       # prototype mouth images of the Multidimensional Morphable Model
  analysis_chunks: 4   # parallel jobs analyzing the corpus frames
  analysis_prior: 1.0  # weight of the Gaussian prior of the analysis fit (larger: fewer wild blends)
  articulation: 1.0    # the synthesized mouth's trajectory moved this many times as far from its mean as the speech model predicts it (a regression's average under-articulates); 1: as predicted
  trajectory:          # phone targets to trajectories: changing these reruns training and synthesis, not the analysis
    order: 2                        # smoothness operator: 1 (first difference) or 2 (second)
    core_fraction: 0.34             # phone targets from the central part of each phone segment (1: all its frames)
    prior_frames: 5                 # a rarely seen phone leans on its class, as if the class gave it this many frames
    closure_weight: 6               # weight of /p b m/ frames' targets, so short closures close (1: like any phone); the phone window and dominance models hold the corpus's closed lips there instead (talkmesh/mmm/closures.py)
    per_dimension_smoothness: true  # one smoothness weight per MMM dimension (false: one for all, as in the paper)
    train_variances: true           # train the phone variances along with the smoothness
    hold_closure_variances: true    # the /p b m/ variances may tighten in training, not loosen (studio seeds 1-5 at 45 s, seeds 1-3 at 90 s and the demo, their own test sentences' closures: 87 of 97 closed with them free and weight 3, 96 held and weight 6; test NRMSE the same within 0.003)
    hold_closed_lips: true          # a regression kept (phone_window, dominance, dominance_window) holds the corpus's closed lips at each /p b m/, learnt where its tracked lips meet (talkmesh/mmm/closures.py); GRID s1's 20 validation takes, the synthesized mouth closes 25 of his 25 closures held, 16 not
    iterations: 100                 # L-BFGS iterations of the training
    variance_pull: 0.01             # pull of the trained variances towards their sample values
    model: [phonemes, phone_window, dominance, dominance_window]  # phones to parameters (the speech model takes it too): phonemes (this section's trajectories, the paper's), phone_window (ridge regression from the phones within window_s of each frame), dominance (Cohen-Massaro coarticulation: phone targets blended by dominance), dominance_window (the dominance model plus a phone-and-audio window fitted to what it leaves), or a list of these, whichever is nearest the corpus's own test sentences; auto: [phonemes, phone_window], the default before (MMM corpus test sentences: GRID s1 0.53 against 0.65, phone_window; demo 0.77 against 0.83, phonemes). With the four, every studio corpus at 90 s keeps dominance_window (seed 0: 0.744 against the phonemes' 0.767); its held-out mouth, seed 0: 26.9 -> 27.2 dB, lip landmarks 2.41 -> 2.29 %, opening 0.929 -> 0.951; seed 1's closures 17 -> 18 of 18
    window_s: 0.36                  # phone_window: the phones read this far either side of each frame, seconds
    remove_take_means: true         # a corpus of many takes: each take's mean brought to the corpus's before training (another day's light, the head's place: 78 % of GRID s1's MMM shape variance); GRID s1's own test sentences 0.525 -> 0.517 (mouth), 0.617 -> 0.581 (speech model); one take: no change
    audio_window_s: 0.08            # phone_window: also the utterance's own log mel energies this far either side of each frame (-80 .. 80 ms), null: the phones alone; GRID s1's own test sentences, the MMM's inner-lip gap against the detector 0.784 -> 0.823
    means_pull: null                # the mouth video's phone targets are the sample means, as in the paper; a number refits them through the trained smoother on the training sentences, held near the sample means by this weight in frames. Refitted (3), a 45 s corpus loses /p b m/ closures (studio seed 1, corpus test sentences 3 of 6 closed, 6 of 6 with the sample means; held-out 9/18 against 18/18; seed 0 closes 17/17 either way)

export:              # the deliverables of every utterance and drive video (results/<kind>/<name>/)
  usd: true          # animation.usdc: the meshes as time-sampled points, with the audio
  glb: true          # animation.glb: morph targets and fitted weights (blendshape_fit.json holds the fit error)
  arkit_csv: true    # arkit.csv (one column per ARKit-named example) and livelinkface.csv (Live Link Face's 52)
  timeline: true     # timeline.tsv/json of speech: words, phones, visemes
  preview: true      # preview.mp4: the face video with its tracked points beside the shaded mesh, with the audio
  blend: false       # animation.blend made by Blender (needs `bash tools/blender/install.sh`)
  fbx: false         # animation.fbx made by Blender
  blender_python: null  # a Python with bpy 4.5; null: $TALKMESH_BLENDER_PYTHON or tools/blender/venv/bin/python

preview:
  height: 240        # panel height in pixels (the mesh panels are square)
  supersample: 2     # anti-aliasing of the mesh renders
  three_quarter_deg: 35  # yaw of the second mesh view

demo:
  seed: 0            # identity of the synthetic speaker (face proportions, skin, layout) and of the performance
  seconds: 90        # corpus length
  width: 640
  height: 480
  held_out: 3        # held-out sentences, never in the corpus
  rig: null          # a folder of ARKit-named blendshape meshes (e.g. the ICT Face Model) instead of the procedural face
  supersample: 1     # anti-aliasing of the renderer (sub-pixels per pixel along each axis)
  film_chunks: 4     # the corpus is rendered in this many parallel jobs
