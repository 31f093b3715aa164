# More test sentences for the GRID preset: 20 more of GRID s1's clips at positions 2 modulo 10 of the 250 by
# name (12, 22, 32, 42, 62, ...; the preset's own 5 are positions 2, 52, 102, 152, 202, so 25 in all), never in training
# (positions 0 and 1 modulo 5) nor in the speaker aligner's validation (3 and 4). With the preset:
#   snakemake --cores 2 --configfile presets/grid_s1.yaml presets/grid_s1_more_tests.yaml
# results/metrics/real_speaker.json then measures all 25. Exports and previews are off, for time: about 16 minutes
# more on 2 cores after the preset.

utterances:
  bbwgzn: {audio: ../shared/data/video/grid_s1/video/bbwgzn.mpg, transcript: ../shared/data/video/grid_s1/align/bbwgzn.align}
  bgbu5a: {audio: ../shared/data/video/grid_s1/video/bgbu5a.mpg, transcript: ../shared/data/video/grid_s1/align/bgbu5a.align}
  bram5a: {audio: ../shared/data/video/grid_s1/video/bram5a.mpg, transcript: ../shared/data/video/grid_s1/align/bram5a.align}
  brwg7s: {audio: ../shared/data/video/grid_s1/video/brwg7s.mpg, transcript: ../shared/data/video/grid_s1/align/brwg7s.align}
  lbaq5s: {audio: ../shared/data/video/grid_s1/video/lbaq5s.mpg, transcript: ../shared/data/video/grid_s1/align/lbaq5s.align}
  lbwe5s: {audio: ../shared/data/video/grid_s1/video/lbwe5s.mpg, transcript: ../shared/data/video/grid_s1/align/lbwe5s.align}
  lgbs7s: {audio: ../shared/data/video/grid_s1/video/lgbs7s.mpg, transcript: ../shared/data/video/grid_s1/align/lgbs7s.align}
  lrak9a: {audio: ../shared/data/video/grid_s1/video/lrak9a.mpg, transcript: ../shared/data/video/grid_s1/align/lrak9a.align}
  lwbl9a: {audio: ../shared/data/video/grid_s1/video/lwbl9a.mpg, transcript: ../shared/data/video/grid_s1/align/lwbl9a.align}
  pbac2p: {audio: ../shared/data/video/grid_s1/video/pbac2p.mpg, transcript: ../shared/data/video/grid_s1/align/pbac2p.align}
  pbio5s: {audio: ../shared/data/video/grid_s1/video/pbio5s.mpg, transcript: ../shared/data/video/grid_s1/align/pbio5s.align}
  pgbe3s: {audio: ../shared/data/video/grid_s1/video/pgbe3s.mpg, transcript: ../shared/data/video/grid_s1/align/pgbe3s.align}
  pric3s: {audio: ../shared/data/video/grid_s1/video/pric3s.mpg, transcript: ../shared/data/video/grid_s1/align/pric3s.align}
  pwaq2p: {audio: ../shared/data/video/grid_s1/video/pwaq2p.mpg, transcript: ../shared/data/video/grid_s1/align/pwaq2p.align}
  pwwe2p: {audio: ../shared/data/video/grid_s1/video/pwwe2p.mpg, transcript: ../shared/data/video/grid_s1/align/pwwe2p.align}
  sbbn7s: {audio: ../shared/data/video/grid_s1/video/sbbn7s.mpg, transcript: ../shared/data/video/grid_s1/align/sbbn7s.align}
  sgio7s: {audio: ../shared/data/video/grid_s1/video/sgio7s.mpg, transcript: ../shared/data/video/grid_s1/align/sgio7s.align}
  srbb5s: {audio: ../shared/data/video/grid_s1/video/srbb5s.mpg, transcript: ../shared/data/video/grid_s1/align/srbb5s.align}
  srwo7s: {audio: ../shared/data/video/grid_s1/video/srwo7s.mpg, transcript: ../shared/data/video/grid_s1/align/srwo7s.align}
  swib3s: {audio: ../shared/data/video/grid_s1/video/swib3s.mpg, transcript: ../shared/data/video/grid_s1/align/swib3s.align}

drive:
  bbwgzn: {video: ../shared/data/video/grid_s1/video/bbwgzn.mpg, points: null}
  bgbu5a: {video: ../shared/data/video/grid_s1/video/bgbu5a.mpg, points: null}
  bram5a: {video: ../shared/data/video/grid_s1/video/bram5a.mpg, points: null}
  brwg7s: {video: ../shared/data/video/grid_s1/video/brwg7s.mpg, points: null}
  lbaq5s: {video: ../shared/data/video/grid_s1/video/lbaq5s.mpg, points: null}
  lbwe5s: {video: ../shared/data/video/grid_s1/video/lbwe5s.mpg, points: null}
  lgbs7s: {video: ../shared/data/video/grid_s1/video/lgbs7s.mpg, points: null}
  lrak9a: {video: ../shared/data/video/grid_s1/video/lrak9a.mpg, points: null}
  lwbl9a: {video: ../shared/data/video/grid_s1/video/lwbl9a.mpg, points: null}
  pbac2p: {video: ../shared/data/video/grid_s1/video/pbac2p.mpg, points: null}
  pbio5s: {video: ../shared/data/video/grid_s1/video/pbio5s.mpg, points: null}
  pgbe3s: {video: ../shared/data/video/grid_s1/video/pgbe3s.mpg, points: null}
  pric3s: {video: ../shared/data/video/grid_s1/video/pric3s.mpg, points: null}
  pwaq2p: {video: ../shared/data/video/grid_s1/video/pwaq2p.mpg, points: null}
  pwwe2p: {video: ../shared/data/video/grid_s1/video/pwwe2p.mpg, points: null}
  sbbn7s: {video: ../shared/data/video/grid_s1/video/sbbn7s.mpg, points: null}
  sgio7s: {video: ../shared/data/video/grid_s1/video/sgio7s.mpg, points: null}
  srbb5s: {video: ../shared/data/video/grid_s1/video/srbb5s.mpg, points: null}
  srwo7s: {video: ../shared/data/video/grid_s1/video/srwo7s.mpg, points: null}
  swib3s: {video: ../shared/data/video/grid_s1/video/swib3s.mpg, points: null}

export: {usd: false, glb: false, arkit_csv: false, timeline: false, preview: false}
