# Open Job Description job template: render an animation's frames with raylit, in chunks of frames.
# Check it with `openjd check farm/openjd/raylit-frames.yaml`; run it on this machine with
#   openjd run farm/openjd/raylit-frames.yaml -p SceneFile=$PWD/assets/CesiumMan/CesiumMan.gltf \
#     -p OutputDir=$PWD/out -p Frames=0-47 -p ChunkSize=12
# (farm/README.md). Each task is one chunk: the task parameter Frame holds the chunk as an OpenJD range
# expression (`0-11`; `3,6,7` or `1-5:2` where the frame list has gaps or a step), which the task's
# script turns into raylit's own list syntax (`0..11`, `3,6,7`, `1,3,5`) before it starts
# `raylit render --frames LIST --skip-existing`: a retried or requeued chunk renders only the frames not on disk yet. Frame N of a
# split run is byte-identical to frame N of a single process, so any chunking gives the same files.
# The script is bash: the template is for Linux and macOS workers.
specificationVersion: jobtemplate-2023-09
extensions:
  - TASK_CHUNKING
name: "raylit frames {{Param.Frames}}"
description: >
  Renders frames of a glTF animation with raylit, one chunk of frames per task, each frame written
  atomically to OutputDir/OutputPattern.
parameterDefinitions:
  - name: SceneFile
    type: PATH
    objectType: FILE
    dataFlow: IN
    description: The glTF 2.0 scene (.gltf or .glb) to render.
    userInterface:
      control: CHOOSE_INPUT_FILE
      label: Scene
      fileFilters:
        - label: glTF scenes
          patterns: ["*.gltf", "*.glb"]
  - name: OutputDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
    description: The folder the frames are written to (created when missing).
    userInterface:
      control: CHOOSE_DIRECTORY
      label: Output folder
  - name: OutputPattern
    type: STRING
    default: "frame_####.png"
    minLength: 1
    description: >
      File name of each frame inside OutputDir: each run of '#' becomes the zero-padded frame number;
      the extension picks the format (.png, .exr, .hdr).
  - name: Frames
    type: STRING
    default: "0-47"
    minLength: 1
    description: >
      The frames, as an OpenJD range expression: '0-47', '1-9:2', '1,5,10-20'. Frame N is at N / Fps
      seconds.
  - name: ChunkSize
    type: INT
    default: 8
    minValue: 1
    description: The most frames one task renders.
  - name: Width
    type: INT
    default: 1280
    minValue: 1
  - name: Height
    type: INT
    default: 720
    minValue: 1
  - name: Spp
    type: INT
    default: 1
    minValue: 1
    description: Samples per pixel.
  - name: Fps
    type: FLOAT
    default: 24
    minValue: 0.001
    description: Frames per second of the animation.
  - name: Animation
    type: STRING
    default: ""
    description: The animation to play, by name or index; empty for the file's first.
  - name: Camera
    type: STRING
    default: ""
    description: The camera, by node name or index; empty for the first camera (or an automatic framing).
  - name: AutoExposure
    type: STRING
    default: "false"
    allowedValues: ["false", "true"]
    description: >
      'true': one automatic exposure for the whole sequence, metered on the clip, so every chunk gets
      the same EV.
  - name: RaylitExecutable
    type: STRING
    default: raylit
    minLength: 1
    description: The raylit program on the worker hosts, by name (looked up on the PATH) or path.
steps:
  - name: Render
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: CHUNK[INT]
          range: "{{Param.Frames}}"
          chunks:
            defaultTaskCount: "{{Param.ChunkSize}}"
            # Frames are independent of each other, so a chunk may skip over gaps in the list: the
            # chunks hold at most ChunkSize frames each whatever the list's shape.
            rangeConstraint: NONCONTIGUOUS
    script:
      actions:
        onRun:
          command: bash
          args:
            - "{{Task.File.Render}}"
            - "{{Task.Param.Frame}}"
            - "{{Param.RaylitExecutable}}"
            - "{{Param.SceneFile}}"
            - "{{Param.OutputDir}}"
            - "{{Param.OutputPattern}}"
            - "{{Param.Width}}"
            - "{{Param.Height}}"
            - "{{Param.Spp}}"
            - "{{Param.Fps}}"
            - "{{Param.Animation}}"
            - "{{Param.Camera}}"
            - "{{Param.AutoExposure}}"
          # On a cancel, raylit gets SIGTERM, finishes the frame in flight and exits with 143; the
          # frames it did not render are left for a requeued task (--skip-existing).
          cancelation:
            mode: NOTIFY_THEN_TERMINATE
            notifyPeriodInSeconds: 120
      embeddedFiles:
        - name: Render
          type: TEXT
          data: |
            set -euo pipefail
            chunk=$1 raylit=$2 scene=$3 out_dir=$4 pattern=$5 width=$6 height=$7 spp=$8 fps=$9
            animation=${10} camera=${11} auto_exposure=${12}
            # The chunk is an OpenJD range expression: comma-separated items N, A-B or A-B:S. raylit
            # reads N and A..B; an item with a step is written out frame by frame.
            frames=
            IFS=, read -ra items <<< "$chunk"
            for item in "${items[@]}"; do
              if [[ $item =~ ^([0-9]+)$ ]]; then
                list=$item
              elif [[ $item =~ ^([0-9]+)-([0-9]+)$ ]]; then
                list="${BASH_REMATCH[1]}..${BASH_REMATCH[2]}"
              elif [[ $item =~ ^([0-9]+)-([0-9]+):([0-9]+)$ ]]; then
                list=$(seq -s, "${BASH_REMATCH[1]}" "${BASH_REMATCH[3]}" "${BASH_REMATCH[2]}")
              else
                echo "raylit-frames: cannot read the chunk '$chunk' (item '$item')" >&2
                exit 2
              fi
              frames=${frames:+$frames,}$list
            done
            args=(render "$scene" -o "$out_dir/$pattern" --frames "$frames" --skip-existing
                  --width "$width" --height "$height" --spp "$spp" --fps "$fps")
            if [ -n "$animation" ]; then args+=(--animation "$animation"); fi
            if [ -n "$camera" ]; then args+=(--camera "$camera"); fi
            if [ "$auto_exposure" = true ]; then args+=(--auto-exposure); fi
            echo "openjd_status: frames $frames"
            # exec: raylit itself receives the cancel's SIGTERM, and its exit status is the task's.
            exec "$raylit" "${args[@]}"
