specificationVersion: 'jobtemplate-2023-09'
name: Flakelab Paint Views
description: >
  Renders the predefined views of every paint of a list with Blender and the Flakelab extension
  (one task per paint, so a bad paint fails its own task only), and exports the paints' asset
  library, MaterialX, USD and material tables (one task, which names and leaves out a paint it
  cannot read). Workers: Linux or macOS with bash, Blender and the Flakelab extension installed.

parameterDefinitions:
- name: BlenderCommand
  type: STRING
  default: blender
  description: The Blender executable on the workers.
- name: PaintList
  type: PATH
  objectType: FILE
  dataFlow: IN
  description: >
    A text file with one paint per line: a flakelab.paint/2 file (relative to the list's folder,
    or absolute) or preset:NAME. Blank lines and lines starting with # are skipped.
- name: PaintCount
  type: INT
  minValue: 1
  description: How many paints the list names (one render task each).
- name: OutputDir
  type: PATH
  objectType: DIRECTORY
  dataFlow: OUT
  description: Folder for views/<paint>/*.png, library/, materialx/, usd/ and tables/.
- name: Views
  type: STRING
  default: all
  description: all, or a comma-separated list of the predefined views.
- name: Size
  type: STRING
  default: 640x480
  description: WIDTHxHEIGHT of each view.
- name: Samples
  type: INT
  default: 32
  minValue: 1
  description: Cycles samples per pixel.

steps:
- name: Render
  description: The predefined views of one paint and its contact sheet.
  parameterSpace:
    taskParameterDefinitions:
    - name: Index
      type: INT
      range: "1-{{Param.PaintCount}}"
  script:
    actions:
      onRun:
        command: bash
        args: ['{{Task.File.Run}}']
    embeddedFiles:
    - name: Run
      type: TEXT
      data: |
        set -euo pipefail
        list='{{Param.PaintList}}'
        paint=$(grep -v -e '^[[:space:]]*$' -e '^[[:space:]]*#' "$list" | sed -n '{{Task.Param.Index}}p' | tr -d '\r')
        if [ -z "$paint" ]; then echo "no paint number {{Task.Param.Index}} in $list (PaintCount is larger than the list)" >&2; exit 2; fi
        case "$paint" in preset:*|/*) ;; *) paint="$(dirname "$list")/$paint" ;; esac
        exec '{{Param.BlenderCommand}}' --background --command flakelab render "$paint" -o '{{Param.OutputDir}}/views' \
          --views '{{Param.Views}}' --size '{{Param.Size}}' --samples '{{Param.Samples}}'

- name: Export
  description: >
    The asset library, MaterialX, USD and material tables of every paint that can be read. It
    reads the paint files, not the renders, so it does not wait for the Render step (a bad paint's
    failed render cannot hold it back).
  script:
    actions:
      onRun:
        command: bash
        args: ['{{Task.File.Run}}']
    embeddedFiles:
    - name: Run
      type: TEXT
      data: |
        set -euo pipefail
        list='{{Param.PaintList}}'
        paints=()
        while IFS= read -r paint; do
          paint=${paint%$'\r'}
          case "$paint" in ''|'#'*) continue ;; preset:*|/*) ;; *) paint="$(dirname "$list")/$paint" ;; esac
          paints+=("$paint")
        done < <(grep -v -e '^[[:space:]]*$' -e '^[[:space:]]*#' "$list")
        out='{{Param.OutputDir}}'
        exec '{{Param.BlenderCommand}}' --background --command flakelab export "${paints[@]}" \
          --library "$out/library/flakelab_paints.blend" --materialx "$out/materialx" --usd "$out/usd" --exr "$out/tables" \
          --skip-invalid
