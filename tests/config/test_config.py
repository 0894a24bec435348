"""hairgen/config/: YAML -> Config, and its one-line error messages (SPEC §8, STYLE "Config
and errors"). One small bad config per failure, each pinned to its exact message."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pydantic
import pytest
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hairgen.config import (Config, Material, config_schema, estimate_vertices, load_config,
                            parse_config, resolved_dict)
from hairgen.errors import ConfigError
from tests.helpers import ROOT
from tests.helpers.configs import NAME, error_of

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
TOP_KEYS = ("name, seed, shape, sampling, displacement, seam, decimate, uv, material, bake, "
            "export, preview, head, strands, cards, limits, variants")


# (failure, config text, the exact message)
BAD = [
    # the file as a whole
    ("empty_file", "", "bad.yaml: expected a mapping of config keys, found an empty file"),
    ("only_comments", "# nothing\n\n",
     "bad.yaml: expected a mapping of config keys, found an empty file"),
    ("top_level_list", "- a\n- b\n",
     "bad.yaml: line 1: expected a mapping of config keys, found a list"),
    ("top_level_string", "hair\n",
     "bad.yaml: line 1: expected a mapping of config keys, found the string 'hair'"),
    ("unclosed_flow_list", "name: x\nexport: {formats: [obj\n",
     "bad.yaml: line 3: expected valid YAML, found a syntax error (expected ',' or ']', but got "
     "'<stream end>')"),
    ("value_with_colon", "name: x\nseed: a: b\n",
     "bad.yaml: line 2: expected valid YAML, found a syntax error (mapping values are not "
     "allowed here)"),
    ("tab_indent", "shape:\n\tradius: 0.1\n",
     "bad.yaml: line 2: expected valid YAML, found a syntax error (found character '\\t' that "
     "cannot start any token)"),
    ("two_documents", "name: a\n---\nname: b\n",
     "bad.yaml: line 2: expected valid YAML, found a syntax error (expected a single document in "
     "the stream but found another document)"),
    ("undefined_alias", "name: *nope\n",
     "bad.yaml: line 1: expected valid YAML, found a syntax error (found undefined alias 'nope')"),
    ("nul_character", "name: x\nseed: 3\x00\n",
     "bad.yaml: line 2: expected YAML text, found the control character U+0000"),
    ("escape_character", "name: \"a\x1bb\"\n",
     "bad.yaml: line 1: expected YAML text, found the control character U+001B"),
    # YAML structure
    ("duplicate_key", "shape:\n  radius: 0.1\n  height: 0.3\n  radius: 0.2\n",
     "bad.yaml: shape.radius (line 4): expected each key once, found it again (first on line 2)"),
    ("duplicate_key_in_list_item", "displacement:\n  waves:\n    - {freq: 1, amp: 1, freq: 2}\n",
     "bad.yaml: displacement.waves[0].freq (line 3): expected each key once, found it again "
     "(first on line 3)"),
    ("number_as_key", "sampling:\n  8: 16\n",
     "bad.yaml: sampling (line 2): expected a key name, found the key 8"),
    ("python_tag", "name: !!python/object/apply:os.system [ls]\n",
     "bad.yaml: name (line 1): expected plain YAML data, found the tag "
     "!!python/object/apply:os.system"),
    ("set_tag", "export:\n  formats: !!set {obj, glb}\n",
     "bad.yaml: export.formats (line 2): expected plain YAML data, found the tag !!set"),
    # unknown keys
    ("misspelt_key", "shape:\n  radius: 0.1\ndisplacement:\n  alpha: 0.02\n  nosie: {amp: 0.1}\n",
     "bad.yaml: displacement.nosie (line 5): unknown key; did you mean 'noise'?"),
    ("misspelt_section", "smapling:\n  segments: 64\n",
     "bad.yaml: smapling (line 1): unknown key; did you mean 'sampling'?"),
    ("misspelt_key_wrong_case", "sampling:\n  Segments: 64\n",
     "bad.yaml: sampling.Segments (line 2): unknown key; did you mean 'segments'?"),
    ("key_in_wrong_section", "name: x\nsegments: 64\n",
     "bad.yaml: segments (line 2): unknown key here; did you mean 'sampling.segments'?"),
    ("unknown_key", "colour: red\n",
     f"bad.yaml: colour (line 1): unknown key; expected one of {TOP_KEYS}"),
    ("unknown_key_in_term", "displacement:\n  locks:\n    - {freq: 8, amp: 0.1, phase: 1}\n",
     "bad.yaml: displacement.locks[0].phase (line 3): unknown key; expected one of freq, amp"),
    # wrong types
    ("bool_as_int", "sampling:\n  segments: true\n",
     "bad.yaml: sampling.segments (line 2): expected an even integer >= 8, found true"),
    ("bool_as_float", "shape:\n  radius: yes\n",
     "bad.yaml: shape.radius (line 2): expected a number > 0 and <= 100, found true"),
    ("string_as_float", "shape:\n  radius: '0.1'\n",
     "bad.yaml: shape.radius (line 2): expected a number > 0 and <= 100, found the string '0.1'"),
    ("float_as_int", "sampling:\n  cap_rings: 16.0\n",
     "bad.yaml: sampling.cap_rings (line 2): expected an integer >= 2, found 16.0"),
    ("int_as_bool", "preview:\n  enabled: 1\n",
     "bad.yaml: preview.enabled (line 2): expected true or false, found 1"),
    ("number_as_name", "name: 42\n", f"bad.yaml: name (line 1): expected {NAME}, found 42"),
    ("null_section", "shape:\n",
     "bad.yaml: shape (line 1): expected a mapping with keys radius, height, cap, back, found "
     "null"),
    ("section_as_number", "sampling: 64\n",
     "bad.yaml: sampling (line 1): expected a mapping with keys segments, cap_rings, "
     "back_rings, found 64"),
    ("waves_as_mapping", "displacement:\n  waves: {freq: 4, amp: 0.2}\n",
     "bad.yaml: displacement.waves (line 2): expected a list, each item a mapping with keys freq, "
     "amp, found {freq: 4, amp: 0.2}"),
    ("term_as_list", "displacement:\n  sway:\n    - [1, 0.02]\n",
     "bad.yaml: displacement.sway[0] (line 3): expected a mapping with keys freq, amp, "
     "found [1, 0.02]"),
    ("term_without_amp", "displacement:\n  waves:\n    - freq: 4\n",
     "bad.yaml: displacement.waves[0].amp (line 3): expected a number, found nothing (the key "
     "is missing)"),
    ("color_as_string", "material:\n  color: 0.3, 0.2, 0.1\n",
     "bad.yaml: material.color (line 2): expected a list of 3 items, each a number >= 0 and <= 1, "
     "found the string '0.3, 0.2, 0.1'"),
    ("date_as_seed", "seed: 2024-05-01\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found 2024-05-01"),
    # out of range
    ("odd_segments", "shape: {radius: 0.1}\nsampling:\n  cap_rings: 8\n  segments: 9\n",
     "bad.yaml: sampling.segments (line 4): expected an even integer >= 8, found 9"),
    ("too_few_segments", "sampling: {segments: 4}\n",
     "bad.yaml: sampling.segments (line 1): expected an even integer >= 8, found 4"),
    ("zero_radius", "shape: {radius: 0}\n",
     "bad.yaml: shape.radius (line 1): expected a number > 0 and <= 100, found 0"),
    ("negative_height", "shape:\n  height: -0.3\n",
     "bad.yaml: shape.height (line 2): expected a number > 0 and <= 1000, found -0.3"),
    ("nan_alpha", "displacement:\n  alpha: .nan\n",
     "bad.yaml: displacement.alpha (line 2): expected a finite number, found .nan"),
    ("inf_amp", "displacement:\n  waves:\n    - {freq: 4, amp: -.inf}\n",
     "bad.yaml: displacement.waves[0].amp (line 3): expected a finite number, found -.inf"),
    ("fractional_lock_freq",
     "displacement:\n  locks:\n    - {freq: 24, amp: 0.1}\n    - {freq: 7.5, amp: 0.05}\n",
     "bad.yaml: displacement.locks[1].freq (line 4): expected a whole number >= -1000000 and "
     "<= 1000000, found 7.5"),
    ("wave_freq_past_float64s_phase",
     "displacement:\n  waves:\n    - {freq: 1.0e+30, amp: 0.1}\n",
     "bad.yaml: displacement.waves[0].freq (line 3): expected a number >= -1000000 and "
     "<= 1000000, found 1e+30"),
    ("too_many_octaves", "displacement:\n  noise:\n    octaves: 17\n",
     "bad.yaml: displacement.noise.octaves (line 3): expected an integer >= 1 and <= 16, found 17"),
    ("zero_cap_width", "shape:\n  cap: {width: 0}\n",
     "bad.yaml: shape.cap.width (line 2): expected a number > 0 and <= 10, found 0"),
    ("negative_cap_depth", "shape:\n  cap:\n    depth: -1.1\n",
     "bad.yaml: shape.cap.depth (line 3): expected a number > 0 and <= 10, found -1.1"),
    ("nan_cap_height", "shape:\n  cap:\n    height: .nan\n",
     "bad.yaml: shape.cap.height (line 3): expected a finite number > 0 and <= 10, found .nan"),
    ("zero_tip_scale", "shape: {back: {tip_scale: 0}}\n",
     "bad.yaml: shape.back.tip_scale (line 1): expected a number > 0 and <= 10, found 0"),
    ("inf_tip_scale", "shape:\n  back:\n    tip_scale: .inf\n",
     "bad.yaml: shape.back.tip_scale (line 3): expected a finite number > 0 and <= 10, found "
     ".inf"),
    ("tip_scale_as_string", "shape: {back: {tip_scale: wide}}\n",
     "bad.yaml: shape.back.tip_scale (line 1): expected a number > 0 and <= 10, found the "
     "string 'wide'"),
    ("cap_as_number", "shape: {cap: 1.2}\n",
     "bad.yaml: shape.cap (line 1): expected a mapping with keys width, depth, height, "
     "found 1.2"),
    # shapes the default displacement (reach along N 0.02·(0.25 + 0.145 + 0.1·1.9375) = 11.8 mm)
    # or the given one folds (config.folds): the key, its limit and why; the reach
    # counts what the flow and the sway take of the shell's stretch (config.budget.bends),
    # and the limit is raised where the rest of the budget needs more
    ("cap_too_flat", "shape:\n  cap:\n    height: 0.3\n",  # R·h² = 9 mm; h > √(13/100)
     "bad.yaml: line 3: shape.cap.height = 0.3 is too small for this displacement: at least 0.36"),
    ("cap_too_narrow", "shape:\n  cap: {width: 0.2, height: 1.2}\n",  # R·0.2²/1.2 = 3.33 mm
     "bad.yaml: line 2: shape.cap.width = 0.2 is too small for this displacement: at least 0.424"),
    ("radius_within_reach", "shape: {radius: 0.01}\n",  # the paper's sphere, 10 mm < 11.8 mm
     "bad.yaml: line 1: shape.radius = 0.01 is too small for this displacement: at least 0.0125"),
    ("tips_too_narrow", "shape:\n  back: {tip_scale: 0.1}\n",  # R·0.1 = 10 mm
     "bad.yaml: line 2: shape.back.tip_scale = 0.1 is too small for this displacement: at "
     "least 0.129"),
    ("back_flares_too_fast", "shape:\n  height: 0.05\n  back: {tip_scale: 2.5}\n",
     # H²/(6·1.5·R) = 2.78 mm; |t − 1| < H²/(6·R·20 mm) = 0.208, raised where the flow's share
     # of the stretch shrinks with |t − 1|
     "bad.yaml: line 3: shape.back.tip_scale = 2.5 is too large for this displacement: at "
     "most 1.3"),
    ("flow_folds_a_flat_cap",  # q* = (√(β² + 4) − β)/2 = 0.3459, β = 4/(0.5π)
     "displacement: {alpha: 0.5, waves: [], locks: [], sway: [], noise: {amp: 0}}\n"
     "shape: {cap: {height: 0.1}}\n",
     "bad.yaml: line 2: shape.cap.height = 0.1 is too small for this displacement: at least 0.346"),
    # q* = 0.288 for β = 1/(0.1π), raised as the sway also turns the rings over
    ("sway_folds_a_narrow_rim",
     "displacement:\n  alpha: 0.1\n  flow: false\n  waves: []\n  locks: []\n"
     "  sway: [{freq: 0.5, amp: 1}]\n  noise: {amp: 0}\nseam: {blend: 0}\n"
     "shape: {cap: {depth: 0.25, height: 0.5}}\n",
     "bad.yaml: line 9: shape.cap.depth = 0.25 is too small for this displacement: at least 0.377"),
    # the displacement outside the budget: the key the file writes (the rest default.yaml's)
    # with the other that contributes most, and the largest value that builds
    ("sway_too_strong", "displacement:\n  sway:\n    - {freq: 1, amp: 5}\n",
     "bad.yaml: line 3: displacement.sway[0].amp = 5 is too large with displacement.alpha = "
     "0.02: at most 4.61"),
    ("alpha_too_large", "displacement:\n  alpha: 0.1\n",
     "bad.yaml: line 2: displacement.alpha = 0.1 is too large with displacement.sway[0].amp = "
     "1.3: at most 0.0709"),
    ("blend_too_wide", "seam: {blend: 0.6}\n",
     "bad.yaml: seam.blend (line 1): expected a number >= 0 and <= 0.5, found 0.6"),
    ("negative_seed", "seed: -1\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found -1"),
    ("huge_seed", "seed: 9223372036854775808\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found 9223372036854775808"),
    ("seed_a_json_double_rounds", "seed: 9007199254740993\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found 9007199254740993"),
    ("seed_at_the_json_double_limit", "seed: 9007199254740992\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found 9007199254740992"),
    ("color_too_short", "material:\n  color: [0.3, 0.2]\n",
     "bad.yaml: material.color (line 2): expected a list of 3 items, each a number >= 0 and <= 1, "
     "found [0.3, 0.2]"),
    ("color_out_of_range", "material:\n  color:\n    - 0.3\n    - 1.5\n    - 0.1\n",
     "bad.yaml: material.color[1] (line 4): expected a number >= 0 and <= 1, found 1.5"),
    ("zero_roughness", "material: {roughness: 0}\n",
     "bad.yaml: material.roughness (line 1): expected a number > 0 and <= 1, found 0"),
    ("small_target_faces", "decimate: {target_faces: 10}\n",
     "bad.yaml: decimate.target_faces (line 1): expected an integer >= 100 or null, found 10"),
    ("small_preview", "preview: {width: 8}\n",
     "bad.yaml: preview.width (line 1): expected an integer >= 16 and <= 8192, found 8"),
    # names
    ("name_with_slash", "name: hair/bob\n",
     f"bad.yaml: name (line 1): expected {NAME}, found 'hair/bob'"),
    ("name_with_backslash", "name: 'hair\\bob'\n",
     f"bad.yaml: name (line 1): expected {NAME}, found 'hair\\\\bob'"),
    ("name_parent_dir", "name: ..\n", f"bad.yaml: name (line 1): expected {NAME}, found '..'"),
    ("name_empty", "name: ''\n", f"bad.yaml: name (line 1): expected {NAME}, found ''"),
    ("name_with_space", "name: wavy hair\n",
     f"bad.yaml: name (line 1): expected {NAME}, found 'wavy hair'"),
    ("name_too_long", f"name: {'a' * 65}\n",
     f"bad.yaml: name (line 1): expected {NAME}, found '{'a' * 40}'... (65 characters)"),
    # choices
    ("decimate_method_typo", "decimate:\n  method: pymesh\n",
     "bad.yaml: decimate.method (line 2): expected one of fast-simplification, pymeshlab, none, "
     "found 'pymesh'; did you mean 'pymeshlab'?"),
    ("uv_method_case", "uv: {method: XATLAS}\n",
     "bad.yaml: uv.method (line 1): expected one of flow, xatlas, none, found 'XATLAS'; did you "
     "mean 'xatlas'?"),
    ("format_typo", "export:\n  formats: [obj, gltf]\n",
     "bad.yaml: export.formats[1] (line 2): expected one of obj, glb, usd, abc, found 'gltf'; "
     "did you mean 'glb'?"),
    ("format_twice", "export:\n  formats: [obj, glb, obj]\n",
     "bad.yaml: export.formats (line 2): expected a list of obj, glb, usd, abc, each at most "
     "once, found ['obj', 'glb', 'obj']"),
    ("abc_without_strands", "export:\n  formats: [usd, abc]\n",
     "bad.yaml: export.formats (line 2): abc needs strands (strands.count > 0)"),
    ("usd_format_unknown", "export: {usd_format: fbx}\n",
     "bad.yaml: export.usd_format (line 1): expected one of usda, usdc, usdz, found 'fbx'"),
    # SPEC §8's lower and upper bounds
    ("cap_rings_too_few", "sampling:\n  cap_rings: 1\n",
     "bad.yaml: sampling.cap_rings (line 2): expected an integer >= 2, found 1"),
    ("back_rings_zero", "sampling:\n  back_rings: 0\n",
     "bad.yaml: sampling.back_rings (line 2): expected an integer >= 1, found 0"),
    ("octaves_zero", "displacement:\n  noise:\n    octaves: 0\n",
     "bad.yaml: displacement.noise.octaves (line 3): expected an integer >= 1 and <= 16, found 0"),
    ("uv_resolution_zero", "uv:\n  resolution: 0\n",
     "bad.yaml: uv.resolution (line 2): expected an integer >= 64 and <= 16384, found 0"),
    ("uv_padding_negative", "uv:\n  padding: -1\n",
     "bad.yaml: uv.padding (line 2): expected an integer >= 0 and <= 64, found -1"),
    ("ratio_zero", "decimate:\n  ratio: 0\n",
     "bad.yaml: decimate.ratio (line 2): expected a number > 0 and <= 1 or null, found 0"),
    ("ratio_above_one", "decimate:\n  ratio: 1.5\n",
     "bad.yaml: decimate.ratio (line 2): expected a number > 0 and <= 1 or null, found 1.5"),
    # cross-field
    ("target_faces_and_ratio", "decimate:\n  target_faces: 20000\n  ratio: 0.5\n",
     "bad.yaml: decimate.ratio (line 3): expected target_faces or ratio, not both, found both"),
    # the LOD chain (SPEC §4), the flow layout (SPEC §5), the strands (SPEC §10)
    ("lods_and_target_faces", "decimate:\n  target_faces: 20000\n  lods: [20000, 5000]\n",
     "bad.yaml: decimate.lods (line 3): expected lods or target_faces/ratio, not both, found "
     "both"),
    ("lods_and_ratio", "decimate: {ratio: 0.1, lods: [20000, 5000]}\n",
     "bad.yaml: decimate.lods (line 1): expected lods or target_faces/ratio, not both, found "
     "both"),
    ("lods_ascending", "decimate:\n  lods: [3000, 12000]\n",
     "bad.yaml: decimate.lods (line 2): expected face budgets in descending order, LOD0 first, "
     "found [3000, 12000]"),
    ("lods_repeated", "decimate:\n  lods: [3000, 3000]\n",
     "bad.yaml: decimate.lods (line 2): expected face budgets in descending order, LOD0 first, "
     "found [3000, 3000]"),
    ("lods_empty", "decimate:\n  lods: []\n",
     "bad.yaml: decimate.lods (line 2): expected a non-empty list, each item an integer >= 100, "
     "or null, found []"),
    ("lods_budget_too_small", "decimate:\n  lods: [5000, 50]\n",
     "bad.yaml: decimate.lods[1] (line 2): expected an integer >= 100, found 50"),
    ("lods_not_a_list", "decimate:\n  lods: 5000\n",
     "bad.yaml: decimate.lods (line 2): expected a non-empty list, each item an integer >= 100, "
     "or null, found 5000"),
    ("lods_without_decimation", "decimate: {method: none, lods: [5000, 1000]}\n",
     "bad.yaml: decimate.lods (line 1): expected no lods with method none (nothing is "
     "decimated), found lods [5000, 1000]"),
    ("lods_with_xatlas", "decimate: {lods: [5000, 1000]}\nuv: {method: xatlas}\n",
     "bad.yaml: uv (line 2): expected uv.method flow or none with decimate.lods (every level "
     "shares one flow layout; xatlas charts each level anew), found xatlas"),
    ("uv_layout_typo", "uv:\n  layout: pakced\n",
     "bad.yaml: uv.layout (line 2): expected one of l-shape, packed, found 'pakced'; did you "
     "mean 'packed'?"),
    ("anisotropy_above_one", "material: {anisotropy: 1.5}\n",
     "bad.yaml: material.anisotropy (line 1): expected a number >= 0 and <= 1, found 1.5"),
    # the colour map's keys (SPEC §10)
    ("root_color_out_of_range", "material: {root_color: [0.2, 1.5, 0.1]}\n",
     "bad.yaml: material.root_color[1] (line 1): expected a number >= 0 and <= 1, found 1.5"),
    ("tip_color_too_short", "material: {tip_color: [0.2, 0.1]}\n",
     "bad.yaml: material.tip_color (line 1): expected a list of 3 items, each a number >= 0 and "
     "<= 1, or null, found [0.2, 0.1]"),
    ("root_color_as_name", "material: {root_color: brown}\n",
     "bad.yaml: material.root_color (line 1): expected a list of 3 items, each a number >= 0 and "
     "<= 1, or null, found the string 'brown'"),
    ("tip_color_misspelt", "material: {tip_colour: [0.2, 0.1, 0.1]}\n",
     "bad.yaml: material.tip_colour (line 1): unknown key; did you mean 'tip_color'?"),
    ("hue_above_half", "material: {variation: {hue: 0.6}}\n",
     "bad.yaml: material.variation.hue (line 1): expected a number >= 0 and <= 0.5, found 0.6"),
    ("value_negative", "material: {variation: {value: -0.1}}\n",
     "bad.yaml: material.variation.value (line 1): expected a number >= 0 and <= 1, found -0.1"),
    ("variation_unknown_key", "material: {variation: {saturation: 0.1}}\n",
     "bad.yaml: material.variation.saturation (line 1): unknown key; expected one of hue, value"),
    ("variation_as_number", "material: {variation: 0.1}\n",
     "bad.yaml: material.variation (line 1): expected a mapping with keys hue, value, found 0.1"),
    # variants (SPEC §9)
    ("variant_key_typo", "variants:\n  grid:\n    sampling.segmnets: [64, 128]\n",
     "bad.yaml: variants.grid['sampling.segmnets'] (line 3): unknown key; did you mean "
     "'sampling.segments'?"),
    ("variant_grid_empty", "variants:\n  grid:\n    shape.height: []\n",
     "bad.yaml: variants.grid['shape.height'] (line 3): expected a non-empty list, found []"),
    ("variant_uniform_reversed", "variants:\n  random:\n    shape.radius: {uniform: [0.2, 0.1]}\n",
     "bad.yaml: variants.random['shape.radius'] (line 3): expected {uniform: [lo, hi]} with lo "
     "<= hi, or {choice: [value, ...]}, found {uniform: [0.2, 0.1]}"),
    ("variant_draw_kind", "variants:\n  random:\n    shape.radius: {unifrom: [0.1, 0.2]}\n",
     "bad.yaml: variants.random['shape.radius'].unifrom (line 3): unknown key; did you mean "
     "'uniform'?"),
    ("variant_dotted_index_typo", "variants:\n  grid:\n    displacement.waves.0.frq: [1, 2]\n",
     "bad.yaml: variants.grid['displacement.waves.0.frq'] (line 3): unknown key; did you mean "
     "'displacement.waves.0.freq'?"),
    ("variant_bracket_index_typo", "variants:\n  grid:\n    displacement.waves[0].frq: [1]\n",
     "bad.yaml: variants.grid['displacement.waves[0].frq'] (line 3): unknown key; did you mean "
     "'displacement.waves[0].freq'?"),
    ("variant_index_on_mapping", "variants:\n  random:\n    shape.0: {choice: [1]}\n",
     "bad.yaml: variants.random['shape.0'] (line 3): unknown key; expected one of radius, "
     "height, cap, back"),
    # size (SPEC §8)
    ("over_max_vertices", "sampling: {segments: 64, cap_rings: 8}\nlimits: {max_vertices: 100}\n",
     "bad.yaml: sampling (line 1): expected at most 100 vertices (limits.max_vertices), found an "
     "estimated 17409 (1 + cap_rings*segments + back_rings*(segments/2 + 1))"),
    # SPEC §10: the maps are baked on the flow chart
    ("maps_without_flow", "uv: {method: xatlas}\nbake: {maps: [normal]}\n",
     "bad.yaml: bake (line 2): expected no maps unless uv.method is flow (maps are baked on the "
     "flow chart), found uv.method xatlas"),
    ("map_twice", "bake: {maps: [normal, normal]}\n",
     "bad.yaml: bake.maps (line 1): expected a list of normal, displacement, color, occlusion, "
     "root, id, depth, each at most once, found ['normal', 'normal']"),
    ("map_misspelt", "bake: {maps: [normal, colour]}\n",
     "bad.yaml: bake.maps[1] (line 1): expected one of normal, displacement, color, occlusion, "
     "root, id, depth, found 'colour'; did you mean 'color'?"),
    ("bake_bits_twelve", "bake: {bits: 12}\n",
     "bad.yaml: bake.bits (line 1): expected one of 8, 16, found 12"),
    ("bake_resolution_too_small", "bake:\n  resolution: 8\n",
     "bad.yaml: bake.resolution (line 2): expected an integer >= 16 and <= 16384, or a non-empty "
     "list of them (one per level, LOD0 first), found 8"),
    ("bake_resolution_list_item", "bake: {resolution: [2048, 8]}\n",
     "bad.yaml: bake.resolution (line 1): expected an integer >= 16 and <= 16384, or a non-empty "
     "list of them (one per level, LOD0 first), found [2048, 8]"),
    ("bake_resolutions_per_level", "decimate: {lods: [5000, 1000]}\n"
     "bake: {resolution: [2048, 1024, 512]}\n",
     "bad.yaml: bake (line 2): expected one bake.resolution per level (2 in decimate.lods), "
     "found 3: [2048, 1024, 512]"),
    ("bake_resolutions_without_lods", "bake: {resolution: [2048, 1024]}\n",
     "bad.yaml: bake (line 1): expected one bake.resolution per level (1 without "
     "decimate.lods), found 2: [2048, 1024]"),
    # SPEC §11: the head's keys (the file itself is checked by hairgen.head, tests/head)
    ("head_without_mesh", "head: {units: cm}\n",
     "bad.yaml: head.mesh (line 1): expected a string, found nothing (the key is missing)"),
    ("head_format_unread", "head: {mesh: heads/a.fbx}\n",
     "bad.yaml: head.mesh (line 1): expected a head file ending .obj, .ply, .stl, .gltf, .glb, "
     ".usd, .usda, .usdc, .usdz, found 'heads/a.fbx'"),
    ("head_units_unknown", "head: {mesh: a.obj, units: inch}\n",
     "bad.yaml: head.units (line 1): expected one of m, cm, mm, auto, found 'inch'"),
    ("head_up_is_forward", "head:\n  mesh: a.obj\n  up: +z\n  forward: +z\n",
     "bad.yaml: head.forward (line 4): expected an axis across head.up (+z), found +z"),
    ("head_up_against_forward", "head:\n  mesh: a.obj\n  up: +y\n  forward: -y\n",
     "bad.yaml: head.forward (line 4): expected an axis across head.up (+y), found -y"),
    ("head_axis_without_sign", "head: {mesh: a.obj, up: y}\n",
     "bad.yaml: head.up (line 1): expected one of +x, -x, +y, -y, +z, -z or null, found 'y'; "
     "did you mean '-y'?"),
    ("head_clearance_negative", "head: {mesh: a.obj, clearance: -0.001}\n",
     "bad.yaml: head.clearance (line 1): expected a number >= 0 and <= 1, found -0.001"),
    # SPEC §12: the strands' limits
    ("strands_count_too_many", "strands: {count: 2000001}\n",
     "bad.yaml: strands.count (line 1): expected an integer >= 0 and <= 2000000, found 2000001"),
    ("strands_count_negative", "strands: {count: -1}\n",
     "bad.yaml: strands.count (line 1): expected an integer >= 0 and <= 2000000, found -1"),
    ("strands_points_too_few", "strands: {points: 3}\n",
     "bad.yaml: strands.points (line 1): expected an integer >= 4 and <= 64, found 3"),
    ("strands_points_too_many", "strands: {points: 65}\n",
     "bad.yaml: strands.points (line 1): expected an integer >= 4 and <= 64, found 65"),
    ("strands_thickness_zero", "strands: {thickness: 0}\n",
     "bad.yaml: strands.thickness (line 1): expected a number > 0 and <= 100, found 0"),
    ("strands_thickness_folds_the_scalp", "strands: {count: 10, thickness: 0.2}\n",
     "bad.yaml: strands.thickness (line 1): expected a number < 0.1 (the cap's smallest radius "
     "of curvature: the scalp folds beyond it), found 0.2"),
    ("strands_thickness_folds_a_flat_cap",
     "shape: {cap: {height: 0.5}}\nstrands: {count: 10, thickness: 0.03}\n",
     "bad.yaml: strands.thickness (line 2): expected a number < 0.025 (the cap's smallest radius "
     "of curvature: the scalp folds beyond it), found 0.03"),
    ("strands_width_root_zero", "strands: {width: {root: 0}}\n",
     "bad.yaml: strands.width.root (line 1): expected a number > 0 and <= 1, found 0"),
    ("strands_width_tip_negative", "strands: {width: {tip: -0.001}}\n",
     "bad.yaml: strands.width.tip (line 1): expected a number > 0 and <= 1, found -0.001"),
    ("strands_width_widens", "strands:\n  width: {root: 0.001, tip: 0.002}\n",
     "bad.yaml: strands.width.tip (line 2): expected a number <= width.root (0.001), found 0.002"),
    ("strands_clump_past_one", "strands: {clump: 1.5}\n",
     "bad.yaml: strands.clump (line 1): expected a number >= 0 and <= 1, found 1.5"),
    ("strands_length_jitter_negative", "strands: {length_jitter: -0.1}\n",
     "bad.yaml: strands.length_jitter (line 1): expected a number >= 0 and <= 1, found -0.1"),
    ("strands_past_max_vertices",
     "strands: {count: 100000, points: 64}\nlimits: {max_vertices: 1000000}\n",
     "bad.yaml: strands.count (line 1): expected at most 1000000 vertices (limits.max_vertices), "
     "found an estimated 524801 of the mesh and 6400000 strand points (count*points)"),
    # SPEC §13: the cards' limits
    ("cards_without_strands", "cards: {}\n",
     "bad.yaml: cards (line 1): cards need strands (strands.count > 0)"),
    ("cards_more_than_strands", "strands: {count: 2000}\ncards:\n  lods: [3000, 100]\n",
     "bad.yaml: cards.lods (line 3): expected at most strands.count (2000) clumps at LOD0, each "
     "drawing a strand of its own, found 3000"),
    ("cards_flyaways_more_than_strands", "strands: {count: 2000}\ncards:\n  flyaways: 3000\n",
     "bad.yaml: cards.flyaways (line 3): expected at most strands.count (2000) flyaways, each "
     "drawing a strand of its own, found 3000"),
    ("cards_levels_not_descending", "strands: {count: 2000}\ncards:\n  lods: [100, 100]\n",
     "bad.yaml: cards.lods (line 3): expected clumps per level in strictly descending order, "
     "LOD0 first, found [100, 100]"),
    ("cards_cutoff_one", "strands: {count: 2000}\ncards:\n  alpha: {cutoff: 1.0}\n",
     "bad.yaml: cards.alpha.cutoff (line 3): expected a number > 0 and < 1, found 1.0"),
    ("cards_cutoff_zero", "strands: {count: 2000}\ncards:\n  alpha: {cutoff: 0}\n",
     "bad.yaml: cards.alpha.cutoff (line 3): expected a number > 0 and < 1, found 0"),
    ("cards_alpha_mode_unknown", "strands: {count: 2000}\ncards:\n  alpha: {mode: clip}\n",
     "bad.yaml: cards.alpha.mode (line 3): expected one of mask, blend, found 'clip'"),
    ("cards_atlas_too_small_for_its_padding",
     "strands: {count: 2000}\ncards:\n  atlas: {resolution: 256, textures: 512}\n",
     "bad.yaml: cards.atlas (line 3): expected textures of at least 24 texels a side (16 and 4 "
     "of padding round them), found 9 for 512 textures at resolution 256 with reserve 0.25"),
    ("cards_atlas_not_a_power_of_two",
     "strands: {count: 2000}\ncards:\n  atlas: {resolution: 1000}\n",
     "bad.yaml: cards.atlas.resolution (line 3): expected a power of two from 256 to 8192, "
     "found 1000"),
    ("cards_atlas_reserve_all", "strands: {count: 2000}\ncards:\n  atlas: {reserve: 0.9}\n",
     "bad.yaml: cards.atlas.reserve (line 3): expected a number >= 0 and < 0.9, found 0.9"),
    ("cards_per_clump_two", "strands: {count: 2000}\ncards:\n  per_clump: 2\n",
     "bad.yaml: cards.per_clump (line 3): expected one of 1, 3, crossed, found 2"),
    ("cards_over_the_default_budget", "strands: {count: 20000}\ncards:\n  lods: [10000, 100]\n",
     "bad.yaml: cards.budgets (line 2): expected at least 4 vertices a card (2 rows of 2): "
     "LOD0's 10000 cards need 40000, found a budget of 30000 (MetaHuman's, the default)"),
    ("cards_budgets_one_per_level",
     "strands: {count: 20000}\ncards:\n  lods: [1000, 100]\n  budgets: [30000]\n",
     "bad.yaml: cards.budgets (line 4): expected one budget per level (2 in cards.lods), found "
     "1: [30000]"),
    ("cards_over_a_budget", "strands: {count: 20000}\ncards:\n  lods: [1000, 100]\n"
     "  per_clump: 3\n  budgets: [30000, 1000]\n",
     "bad.yaml: cards.budgets (line 5): expected at least 4 vertices a card (2 rows of 2): "
     "LOD1's 300 cards need 1200, found a budget of 1000"),
    # several problems: the first in file order (not in the models' field order), and a count
    ("errors_in_file_order", "sampling:\n  segments: 9\nshape:\n  radius: 0\n  height: true\n",
     "bad.yaml: sampling.segments (line 2): expected an even integer >= 8, found 9 (and 2 more)"),
    ("duplicate_and_type_error", "seed: x\nseed: 2\nname: a/b\n",
     "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found the string 'x' "
     "(and 2 more)"),
]


@pytest.mark.parametrize("text, message", [pytest.param(t, m, id=i) for i, t, m in BAD])
def test_bad_config_message(text, message):
    assert error_of(text) == message


def test_every_message_is_one_line_of_at_most_200_characters():
    """STYLE "Config and errors": the key, the value, the limit and a hint, read at a glance."""
    for _, _, message in BAD:
        assert "\n" not in message and len(message) <= 200, message


def test_brief_examples_with_their_file_names():
    text = "name: x\nshape: {radius: 0.1}\nsampling:\n  segments: 9\n"
    assert error_of(text, "configs/x.yaml") == \
        "configs/x.yaml: sampling.segments (line 4): expected an even integer >= 8, found 9"
    text = "name: x\nseed: 1\nshape: {}\nsampling: {}\ndisplacement:\n  alpha: 0.02\n  nosie: {}\n"
    assert error_of(text) == \
        "bad.yaml: displacement.nosie (line 7): unknown key; did you mean 'noise'?"


def test_refused_when_bigger_than_the_machine():
    # 1 + 10^12 + 512 * 500001 vertices exceed any machine; max_vertices is raised out of the way.
    text = ("sampling: {segments: 1000000, cap_rings: 1000000}\n"
            "limits: {max_vertices: 100000000000000}\n")
    assert re.fullmatch(
        r"bad\.yaml: sampling \(line 1\): an estimated 1000256000513 vertices need ~[0-9.]+ GiB "
        r"at peak, over this machine's [0-9.]+ GiB: at most [0-9]+ here "
        r"\(limits\.max_vertices: 100000000000000\)", error_of(text))


# --- good configs -----------------------------------------------------------------------------


def test_the_shipped_configs_validate():
    assert [p.name for p in CONFIGS] == [
        "a-line.yaml", "default.yaml", "explore.yaml", "film.yaml", "fitted.yaml",
        "game-cards.yaml", "game-ready.yaml",
        "gentle-wave.yaml", "paper-figure3.yaml", "rough.yaml", "sleek-straight.yaml",
        "tight-curls.yaml", "tight-waves.yaml", "wavy-bob.yaml", "windswept.yaml"]
    names = {load_config(path).name for path in CONFIGS}
    assert len(names) == len(CONFIGS)


def test_paper_figure3_has_one_wave_three_locks_two_sway_terms():
    d = load_config(ROOT / "configs/paper-figure3.yaml").displacement
    assert (len(d.waves), len(d.locks), len(d.sway)) == (1, 3, 2)  # l, m, n of the paper


def test_explore_is_a_review_sized_batch_over_what_shapes_the_look():
    """configs/explore.yaml: 24-48 valid variants (expand validates each, folds included) over
    wave frequency and depth, lock count, sway, noise and the back's width, at a quarter of
    default.yaml's vertices; every look in configs/ but it is a single asset."""
    from hairgen.batch.variants import expand, varied_keys

    cfg = load_config(ROOT / "configs/explore.yaml")
    variants = expand(cfg, "explore.yaml")
    assert 24 <= len(variants) <= 48
    assert set(varied_keys(cfg)) == {
        "shape.back.tip_scale", "displacement.waves.0.freq", "displacement.waves.0.amp",
        "displacement.locks.0.freq", "displacement.sway.0.amp", "displacement.noise.amp"}
    for key in varied_keys(cfg):
        assert len({str(v.values[key]) for v in variants}) >= 3, key
    default = load_config(ROOT / "configs/default.yaml")
    assert estimate_vertices(cfg) < 0.3 * estimate_vertices(default)
    assert cfg.preview.head and cfg.shape.cap.depth > cfg.shape.cap.width
    others = [p for p in CONFIGS if p.name != "explore.yaml"]
    assert all(load_config(p).variants is None for p in others)


def _key_paths(schema: dict, node: dict, prefix: str = "") -> set[str]:
    while "$ref" in node:
        node = schema["$defs"][node["$ref"].rsplit("/", 1)[-1]]
    for branch in node.get("anyOf", ()):
        if "$ref" in branch:
            return _key_paths(schema, branch, prefix)
    out = set()
    for key, child in node.get("properties", {}).items():
        out.add(prefix + key)
        out |= _key_paths(schema, child, prefix + key + ".")
    return out


def _yaml_paths(data, prefix: str = "") -> set[str]:
    out = set()
    if isinstance(data, dict):
        for key, value in data.items():
            out.add(prefix + key)
            out |= _yaml_paths(value, prefix + key + ".")
    return out


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_config_spells_out_every_key(path):
    schema = config_schema()
    # variants, head and cards are null in the shipped looks, so their keys are not written
    nested = ("variants.", "head.", "cards.")
    every = {p for p in _key_paths(schema, schema) if not p.startswith(nested)}
    written = _yaml_paths(yaml.safe_load(path.read_text()))
    assert {p for p in written if not p.startswith(nested)} == every


def test_the_built_in_defaults_are_default_yaml():
    # SPEC §8: "defaults in configs/default.yaml": a key left out gets exactly its value
    assert Config() == load_config(ROOT / "configs/default.yaml")
    assert resolved_dict(Config()) == resolved_dict(load_config(ROOT / "configs/default.yaml"))
    assert "built-in:" not in (ROOT / "configs/default.yaml").read_text()


def test_a_config_that_leaves_a_section_out_gets_default_yaml_values():
    written = yaml.safe_load((ROOT / "configs/default.yaml").read_text())
    cfg = parse_config("name: x\nseed: 1\n", "x.yaml")
    d = cfg.displacement
    assert [(t.freq, t.amp) for t in d.waves] == [(t["freq"], t["amp"])
                                                  for t in written["displacement"]["waves"]]
    assert [(t.freq, t.amp) for t in d.locks] == [(t["freq"], t["amp"])
                                                  for t in written["displacement"]["locks"]]
    assert [(t.freq, t.amp) for t in d.sway] == [(t["freq"], t["amp"])
                                                 for t in written["displacement"]["sway"]]
    assert d.noise.model_dump() == written["displacement"]["noise"]
    assert cfg.seam.blend == written["seam"]["blend"]
    assert cfg.material.color == tuple(written["material"]["color"])
    # a section given in part keeps default.yaml's values for the keys it leaves out
    noise = parse_config("displacement: {noise: {amp: 0.5}}\n", "x.yaml").displacement.noise
    assert (noise.amp, noise.freq, noise.octaves) == (0.5, written["displacement"]["noise"]["freq"],
                                                      written["displacement"]["noise"]["octaves"])


def test_defaults_fill_missing_keys():
    assert parse_config("name: x\n", "x.yaml") == Config(name="x")
    cfg = parse_config("sampling:\n  segments: 64\n", "x.yaml")
    s = cfg.sampling
    assert (s.segments, s.cap_rings, s.back_rings) == (64, 256, 512)
    assert cfg.decimate.faces_for(1_000_000) == 50_000 and cfg.variants is None


def test_yaml_details_users_expect():
    cfg = parse_config("displacement:\n  alpha: 1e-2\n  waves:\n    - &w {freq: 4, amp: 1}\n"
                       "    - {<<: *w, amp: 2}\n  sway: [*w]\n", "x.yaml")
    assert cfg.displacement.alpha == 0.01  # a YAML 1.2 float, not the string '1e-2'
    assert [(t.freq, t.amp) for t in cfg.displacement.waves] == [(4.0, 1.0), (4.0, 2.0)]
    assert cfg.displacement.sway == cfg.displacement.waves[:1]
    assert type(cfg.displacement.waves[0].amp) is float  # an int amp is held as a float


def test_models_take_lists_where_they_hold_tuples_and_are_frozen():
    assert Material(color=[0.1, 0.2, 0.3]).color == (0.1, 0.2, 0.3)
    cfg = Config.model_validate({"export": {"formats": ["obj"]}})
    assert cfg.export.formats == ("obj",)
    with pytest.raises(pydantic.ValidationError, match="frozen"):
        cfg.name = "other"


# --- files ------------------------------------------------------------------------------------


def test_load_config_file_problems(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.yaml: expected a config file, found no such "):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match=r"expected a config file, found a directory$"):
        load_config(tmp_path)
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError) as info:
        load_config(latin1)
    assert str(info.value) == f"{latin1}: expected UTF-8 text, found the byte 0xe9 at offset 9"


def test_load_config_reads_a_bom_and_names_the_file_as_given(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbfname: bom\nseed: x\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == f"{path}: seed (line 2): expected an integer >= 0 and < 2^53, " \
                              "found the string 'x'"


def test_importing_config_stays_light():
    code = "import sys, hairgen.config; print(sorted(m for m in ('numpy', 'scipy', 'trimesh', " \
           "'numba', 'pxr', 'pyrender', 'pymeshlab') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


# --- any value anywhere: a Config or one clean line --------------------------------------------

_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3)
    | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6)
_PATHS = sorted(p for p in _key_paths(config_schema(), config_schema()))


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(path=st.sampled_from(_PATHS), value=_VALUES)
@example(path="decimate", value="pydantic")  # found by Hypothesis in CI: the value is echoed
def test_any_value_gives_a_config_or_one_clean_line(path, value):
    data: dict = {}
    *parents, leaf = path.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value
    text = yaml.safe_dump(data)
    try:
        parse_config(text, "any.yaml")
    except ConfigError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith("any.yaml: ")
        assert "expected" in message or "unknown key" in message
        # pydantic's own wording never shows (unless the value itself holds it: Hypothesis
        # tries the test's own string literals as values, e.g. the string 'pydantic')
        for word in ("Input should", "pydantic"):
            assert word not in message or word in text


# --- the fold check: its limits and the geometry they rest on -------------------------------

FOLDS = [(i, t, m) for i, t, m in BAD if "for this displacement: at" in m]


@pytest.mark.parametrize("text, message", [pytest.param(t, m, id=i) for i, t, m in FOLDS])
def test_a_fold_limit_is_the_boundary_it_names(text, message):
    """The key set to the printed limit is accepted, 1 % beyond it refused on the same key."""
    key = re.match(r"bad\.yaml: line \d+: ([\w.]+) = ", message).group(1)
    side, limit = re.search(r"(at least|at most) ([0-9.]+)$", message).groups()
    parse_config(text, "bad.yaml", overrides=[f"{key}={limit}"])
    beyond = float(limit) * (0.99 if side == "at least" else 1.01)
    assert error_of(text, overrides=[f"{key}={beyond}"]).startswith(f"--set: {key} = ")


def test_the_shipped_configs_and_moderate_shapes_do_not_fold():
    for factors in ({"width": 0.85, "depth": 1.1, "height": 1.15}, {"width": 1.2, "height": 0.6}):
        for tip in (0.5, 1.4, 2.0):
            parse_config(yaml.safe_dump({"shape": {"cap": factors, "back": {"tip_scale": tip}}}),
                         "x.yaml")


def _principal_radius(P_u, P_v, P_uu, P_uv, P_vv) -> np.ndarray:
    """Smallest principal radius of curvature |1/κ| from the two fundamental forms, (...)."""
    n = np.cross(P_v, P_u)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    E, F, G = dot(P_u, P_u), dot(P_u, P_v), dot(P_v, P_v)
    L, M, N = dot(P_uu, n), dot(P_uv, n), dot(P_vv, n)
    det = E * G - F * F
    mean, gauss = (L * G - 2 * M * F + N * E) / (2 * det), (L * N - M * M) / det
    root = np.sqrt(np.maximum(mean * mean - gauss, 0))
    return 1 / np.maximum(np.abs(mean + root), np.abs(mean - root))


@pytest.mark.parametrize("w, d, h, t, height", [(0.9, 1.15, 1.1, 1.4, 0.3),
                                                (1.3, 0.7, 0.5, 0.6, 0.25),
                                                (0.6, 1.4, 2.0, 2.5, 0.08),
                                                (1.5, 0.5, 0.3, 0.2, 0.4)])
def test_the_sharpest_bends_the_fold_check_uses(w, d, h, t, height):
    """config.folds' closed forms are the smallest radii of curvature of SPEC §1's surfaces,
    sampled on a 601 x 601 (u, v) grid, with their second partials written out here: the cap's
    min²/max of its semi-axes, the back's min(A, B)²/max(A, B)·min(1, t) and
    H²/(6|t − 1|·max(A, B))."""
    r = 0.1
    A, B, C = w * r, d * r, h * r
    u = np.linspace(0, 1, 601)[None, :]
    v = np.linspace(0, 1, 601)[:, None]
    cu, su, tau = np.cos(2 * np.pi * u), np.sin(2 * np.pi * u), 2 * np.pi

    def vec(x, y, z):
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1)

    w_ = v[1:]  # off the pole, where P_u vanishes
    sv, cv, q = np.sin(np.pi * w_ / 2), np.cos(np.pi * w_ / 2), np.pi / 2
    cap = _principal_radius(vec(-tau * A * sv * su, tau * B * sv * cu, 0 * w_),
                            vec(q * A * cv * cu, q * B * cv * su, -q * C * sv),
                            vec(-tau**2 * A * sv * cu, -tau**2 * B * sv * su, 0 * w_),
                            vec(-tau * q * A * cv * su, tau * q * B * cv * cu, 0 * w_),
                            vec(-q**2 * A * sv * cu, -q**2 * B * sv * su, -q**2 * C * cv))
    # attained on the grid but for a tall cap, whose sharpest point is the crown itself
    closed = min(A, B, C) ** 2 / max(A, B, C)
    assert closed * (1 - 1e-12) <= cap.min() <= closed * (1 + 1e-4)
    k = t - 1
    rv, dr, ddr = 1 + k * v * v * (3 - 2 * v), 6 * k * v * (1 - v), 6 * k * (1 - 2 * v)
    back = _principal_radius(vec(-tau * A * rv * su, tau * B * rv * cu, 0 * v),
                             vec(A * dr * cu, B * dr * su, -height + 0 * u),
                             vec(-tau**2 * A * rv * cu, -tau**2 * B * rv * su, 0 * v),
                             vec(-tau * A * dr * su, tau * B * dr * cu, 0 * v),
                             vec(A * ddr * cu, B * ddr * su, 0 * v))
    closed = min(min(A, B) ** 2 / max(A, B) * min(1, t), height**2 / (6 * abs(k) * max(A, B)))
    assert closed * (1 - 1e-12) <= back.min() <= closed * (1 + 1e-9)


def test_a_lod_chain_is_a_config_of_its_own():
    # SPEC §4: lods are the budgets (LOD0 first) and take the place of target_faces / ratio
    cfg = parse_config("decimate: {lods: [50000, 12000, 3000]}\n", "lod.yaml")
    assert cfg.decimate.lods == (50000, 12000, 3000)
    assert cfg.decimate.faces_for(1_000_000) == 50000
    over = load_config(ROOT / "configs/default.yaml", overrides=["decimate.lods=[4000, 1000]"])
    assert over.decimate.lods == (4000, 1000) and over.decimate.target_faces is None
    assert Config().decimate.lods is None and Config().uv.layout == "l-shape"
    assert Config().material.anisotropy == 0.0


def test_the_colour_map_keys_at_their_defaults_leave_the_digest_as_it_was():
    # SPEC §10's material keys change nothing unless set: a config without them keeps the data,
    # digest and batch ids it had before them; one that sets them has them in its manifest
    assert not {"root_color", "tip_color", "variation"} & set(resolved_dict(Config())["material"])
    cfg = parse_config("material: {tip_color: [0.5, 0.4, 0.3], variation: {hue: 0.1}}\n", "x.yaml")
    material = resolved_dict(cfg)["material"]
    assert material["tip_color"] == [0.5, 0.4, 0.3] and material["variation"]["hue"] == 0.1
    assert "root_color" not in material
    assert cfg.material.roots == cfg.material.color and cfg.material.tips == (0.5, 0.4, 0.3)
