# An A-line cut: straight near-black hair with a blunt fringe, cut level a little below the
# chin and flaring toward the ends (the back widens to 1.45 times the rim), barely waved, with
# fine strand grooves and little noise: the shape carries the look.
# Same keys as default.yaml, which explains each; symbols are the paper's:
#   V_w = Σ_i N·sin(2πv·a_i)·b_i + Σ_j N·sin(2πu·c_j)·d_j + Σ_k dPdu·sin(2πv·e_k)·f_k

name: a-line              # asset name and output folder
seed: 31                  # every random draw (noise offsets) comes from it

shape:                    # SPEC §1, metres
  radius: 0.1             # R = Rs = Rc: the cap's and the back's radius
  height: 0.2             # H = Hc: length of the back, joint to tips
  cap:                    # half-ellipsoid, semi-axes in units of R: a head's proportions
    width: 0.9            # side to side (x)
    depth: 1.12           # front to back (y, toward the back)
    height: 1.08          # up to the crown (z)
  back:                   # the back follows the rim's ellipse
    tip_scale: 1.45       # width at the tips relative to the rim: > 1 flares, < 1 narrows

sampling:                 # SPEC §1: intervals of the (u, v) grid
  segments: 1024          # around the full turn of the cap (even; the back gets segments/2)
  cap_rings: 256          # along v on the cap, crown to rim
  back_rings: 512         # along v on the back, joint to tips

displacement:             # SPEC §2
  alpha: 0.02             # α: scale of the whole displacement
  flow: true              # keep the α·dPdv term of the paper
  waves:                  # a_i, b_i: crests across the strands
    - {freq: 1.5, amp: -0.08} # a slight swell, ±1.6 mm
  locks:                  # c_j, d_j: grooves along the strands; freq whole
    - {freq: 14, amp: 0.04}
    - {freq: 40, amp: 0.015}
    - {freq: 96, amp: 0.005}  # strand grooves, 6 mm apart
  sway:                   # e_k, f_k: strands swung sideways
    - {freq: 1, amp: 0.3}
  noise:                  # noise_1/f = amp · Σ_o noise(freq·2^o·P/R + offset_o) / 2^o
    amp: 0.05
    freq: 2.0             # cycles per R
    octaves: 5
    signed: true          # 2·noise − 1 (zero mean) instead of noise
    turbulence: false     # |2·noise − 1|, RenderMan's "dented" look

seam:                     # SPEC §3
  blend: 0.15             # C¹ blend band each side of the joint, fraction of v; 0: plain weld

decimate:                 # SPEC §4
  method: fast-simplification   # fast-simplification | pymeshlab | none
  target_faces: null      # faces to keep; null (and no ratio): 50000
  ratio: null             # or a fraction of the welded mesh's faces; not both
  lods: null              # or a LOD chain's face budgets, descending, LOD0 first

uv:                       # SPEC §5
  method: flow            # flow (strand-aligned) | xatlas | none
  resolution: 2048        # texels along a side
  padding: 4              # texels between charts
  layout: l-shape         # flow chart: l-shape | packed

material:                 # the paper's RenderMan plastic (§4)
  color: [0.08, 0.05, 0.035] # Cs, linear RGB: near black
  roughness: 0.08         # RenderMan roughness
  specular: 0.5           # Ks
  diffuse: 0.5            # Kd
  ambient: 1.0            # Ka
  anisotropy: 0.0         # 0..1: glTF KHR_materials_anisotropy; 0: no extension
  root_color: null        # the colour map (bake.maps: [color]): linear RGB at the roots,
                          #   null: color
  tip_color: null         # ... and at the tips; null: color
  variation: {hue: 0.02, value: 0.15}   # the colour map's spread per lock and strand: hue
                          #   turn (of the wheel), value change (fraction)

bake:                     # SPEC §10: maps from the exact surface, on the flow chart
  resolution: 2048        # texels along a side of each map
  maps: []                # normal (PNG), displacement (OpenEXR), color, occlusion,
                          #   root, id, depth (8-bit PNGs, SPEC §10); []: none
  bits: 16                # 8 | 16: bits per channel of the normal map (games ship 8)
  normal_convention: opengl   # opengl (green up) | directx (Unreal)

export:                   # SPEC §6
  formats: [obj, glb, usd]
  usd_format: usda        # usda | usdc | usdz

preview:                  # SPEC §7
  enabled: true
  width: 1024
  height: 1024
  view: front                # three-quarter-back | back | side | front
  head: true              # a mannequin head inside the shell (the preview only)

head: null                # SPEC §11: {mesh: a head file, units: auto, up, forward,
                          #   clearance: 0.005, rim: 0}: fit the shell to a character

strands:                  # SPEC §12: curves grown through the hair (count 0: none)
  count: 0                # 0..2000000 strands
  points: 16              # 4..64 points per strand, evenly spaced by arc length
  thickness: 0.01         # the hair's depth under the shell, metres (the roots' scalp)
  width: {root: 0.0002, tip: 0.00005}   # metres, tapering root -> tip
  clump: 0.0              # 0..1: gather strands toward the ridges between the locks
  length_jitter: 0.0      # 0..1: the largest fraction a strand is shortened by

cards: null               # SPEC §13: hair cards (see default.yaml)

limits:                   # SPEC §8: refuse a bigger config up front
  max_vertices: 40000000

variants: null            # batch only (SPEC §9): {grid: {dotted.key: [values]}, count: N,
                          #   random: {dotted.key: {uniform: [lo, hi]} | {choice: [values]}}}
