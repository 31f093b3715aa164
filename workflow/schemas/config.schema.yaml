$schema: "https://json-schema.org/draft/2020-12/schema"
title: talkmesh configuration
type: object
additionalProperties: false
properties:
  corpus:
    type: object
    additionalProperties: false
    properties:
      video:
        oneOf:
          - type: ["string", "null"]
          - {type: array, items: {type: string}, minItems: 1}
      transcript:
        oneOf:
          - type: ["string", "null"]
          - {type: array, items: {type: string}, minItems: 1}
  align:
    type: object
    additionalProperties: false
    properties:
      corpus_speaker: {type: boolean}
  meshes:
    type: object
    additionalProperties: false
    properties:
      examples:
        oneOf:
          - type: ["string", "null"]
          - {type: array, items: {type: string}, minItems: 1}
      reference: {type: ["string", "null"]}
      feature_vertices: {type: ["string", "null"]}
      simplify_to: {type: ["integer", "null"], minimum: 100}
  tracking:
    type: object
    additionalProperties: false
    properties:
      points: {type: ["string", "null"]}
      field_of_view_deg:
        oneOf:
          - {enum: [auto, null]}
          - {type: number, exclusiveMinimum: 0, exclusiveMaximum: 180}
      corrections:
        type: object
        additionalProperties:
          type: object
          propertyNames: {pattern: "^[0-9]+$"}
          additionalProperties:
            type: array
            minItems: 48
            maxItems: 48
            items: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
  meshik:
    type: object
    additionalProperties: false
    properties:
      space: {enum: [linear, nonlinear], default: linear}
      speech_from: {enum: [corpus_animation, face_video], default: corpus_animation}
      speech_trajectory:
        type: object
        additionalProperties: false
        default: {means_pull: 3, closure_weight: 3, hold_closure_variances: false, hold_closed_lips: false, model: [phonemes, phone_window, dominance, dominance_window]}
        properties:
          order: {enum: [1, 2]}
          core_fraction: {type: number, exclusiveMinimum: 0, maximum: 1}
          prior_frames: {type: number, minimum: 0}
          closure_weight: {type: number, exclusiveMinimum: 0}
          per_dimension_smoothness: {type: boolean}
          train_variances: {type: boolean}
          hold_closure_variances: {type: boolean}
          hold_closed_lips: {type: boolean}
          iterations: {type: integer, minimum: 0, maximum: 10000}
          variance_pull: {type: number, minimum: 0}
          means_pull: {type: ["number", "null"], exclusiveMinimum: 0}
          model: {oneOf: [{enum: [auto, phonemes, phone_window, dominance, dominance_window]}, {type: array, minItems: 1, uniqueItems: true, items: {enum: [phonemes, phone_window, dominance, dominance_window]}}]}
          window_s: {type: number, exclusiveMinimum: 0, maximum: 2}
          remove_take_means: {type: boolean}
          audio_window_s: {type: ["number", "null"], minimum: 0, maximum: 1}
      constraint_weight: {type: ["number", "null"], exclusiveMinimum: 0, default: 0.01}
      weight_bounds:
        <<: &weight_bounds
          oneOf:
            - type: "null"
            - {type: array, items: {type: number}, minItems: 2, maxItems: 2}
        default: null
      depth: {enum: [blend, free], default: blend}
      smoothing: {type: number, minimum: 0, maximum: 1, default: 0.0}
      point_weights:
        <<: &point_weights
          type: ["object", "null"]
          additionalProperties: {type: number, minimum: 0}
        default: {right_cheek: 0, right_jaw_upper: 0, right_jaw: 0, right_chin: 0, chin: 0, left_chin: 0, left_jaw: 0,
                  left_jaw_upper: 0, left_cheek: 0, lip_inner_right_corner: 0, lip_inner_left_corner: 0}
      drive: &overrides
        type: ["object", "null"]
        additionalProperties: false
        properties:
          space: {enum: [linear, nonlinear]}
          constraint_weight: {type: ["number", "null"], exclusiveMinimum: 0}
          weight_bounds: *weight_bounds
          depth: {enum: [blend, free]}
          smoothing: {type: number, minimum: 0, maximum: 1}
          point_weights: *point_weights
      corpus: *overrides
  utterances:
    type: object
    propertyNames: {pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [audio]
      properties:
        audio: {type: string}
        transcript: {type: ["string", "null"]}
  drive:
    type: object
    propertyNames: {pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [video]
      properties:
        video: {type: string}
        points: {type: ["string", "null"]}
  stabilize:
    type: object
    additionalProperties: false
    properties:
      size: {type: array, items: {type: integer, minimum: 32, maximum: 3840, multipleOf: 2}, minItems: 2, maxItems: 2}
      mask:
        oneOf:
          - {type: "null"}
          - {type: array, items: {type: number}, minItems: 4, maxItems: 4}
      method: {enum: [dis_medium, dis_fast]}
      robust: {enum: [huber, tukey, null]}
      max_iterations: {type: integer, minimum: 1, maximum: 10}
  flow:
    type: object
    additionalProperties: false
    properties:
      method: {enum: [dis_medium, dis_ultrafast, dis_fast, farneback, deepflow]}
      chunks: {type: integer, minimum: 1, maximum: 1024}
  mmm:
    type: object
    additionalProperties: false
    properties:
      prototypes: {type: integer, minimum: 4, maximum: 200}
      analysis_chunks: {type: integer, minimum: 1, maximum: 1024}
      analysis_prior: {type: number, exclusiveMinimum: 0}
      articulation: {type: number, exclusiveMinimum: 0, maximum: 4, default: 1.0}
      trajectory:
        type: object
        additionalProperties: false
        properties:
          order: {enum: [1, 2], default: 2}
          core_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.34}
          prior_frames: {type: number, minimum: 0, default: 5}
          closure_weight: {type: number, exclusiveMinimum: 0, default: 6}
          per_dimension_smoothness: {type: boolean, default: true}
          train_variances: {type: boolean, default: true}
          hold_closure_variances: {type: boolean, default: true}
          hold_closed_lips: {type: boolean, default: true}
          iterations: {type: integer, minimum: 0, maximum: 10000, default: 100}
          variance_pull: {type: number, minimum: 0, default: 0.01}
          means_pull: {type: ["number", "null"], exclusiveMinimum: 0, default: null}
          model: {oneOf: [{enum: [auto, phonemes, phone_window, dominance, dominance_window]}, {type: array, minItems: 1, uniqueItems: true, items: {enum: [phonemes, phone_window, dominance, dominance_window]}}], default: [phonemes, phone_window, dominance, dominance_window]}
          window_s: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.36}
          remove_take_means: {type: boolean, default: true}
          audio_window_s: {type: ["number", "null"], minimum: 0, maximum: 1, default: 0.08}
  export:
    type: object
    additionalProperties: false
    properties:
      usd: {type: boolean}
      glb: {type: boolean}
      arkit_csv: {type: boolean}
      timeline: {type: boolean}
      preview: {type: boolean}
      blend: {type: boolean}
      fbx: {type: boolean}
      blender_python: {type: ["string", "null"]}
  preview:
    type: object
    additionalProperties: false
    properties:
      height: {type: integer, minimum: 32, maximum: 2160, multipleOf: 2}
      supersample: {type: integer, minimum: 1, maximum: 4}
      three_quarter_deg: {type: number, minimum: -90, maximum: 90}
  demo:
    type: object
    additionalProperties: false
    properties:
      seed: {type: integer, minimum: 0}
      seconds: {type: number, exclusiveMinimum: 0, maximum: 3600}
      width: {type: integer, minimum: 64, maximum: 3840, multipleOf: 2}
      height: {type: integer, minimum: 48, maximum: 2160, multipleOf: 2}
      held_out: {type: integer, minimum: 1, maximum: 8}
      rig: {type: ["string", "null"]}
      supersample: {type: integer, minimum: 1, maximum: 4}
      film_chunks: {type: integer, minimum: 1, maximum: 256}
required: [corpus, meshes, tracking, meshik, utterances, drive, stabilize, flow, mmm, export, preview, demo]
