# Explore: a batch (SPEC §9) over the parameters that shape the look most, to pick from rather
# than to find by trial and error. 3 back widths (shape.back.tip_scale) × 12 random draws of
# the crests (displacement.waves: how many along the strands, how deep), the number of broad
# locks round the rim, the sideways sway and the noise: 36 variants on a head-shaped cap, at a
# quarter of default.yaml's sampling and 20,000 faces so that the batch runs in a few minutes
# on two cores, each previewed from the side with the mannequin head.
#
#   hairgen batch configs/explore.yaml            # out/explore/: index.html, contact_sheet.png
#   hairgen config out/explore/explore-<id> > my-look.yaml      # the one you picked
#   hairgen build my-look.yaml                    # the same asset, byte for byte
#
# Rename it (name:) and raise sampling and decimate.target_faces in my-look.yaml for the
# full-size asset (default.yaml's values: 1024, 256, 512 and 50000).
# Same keys as default.yaml, which explains each; symbols are the paper's:
#   V_w = Σ_i N·sin(2πv·a_i)·b_i + Σ_j N·sin(2πu·c_j)·d_j + Σ_k dPdu·sin(2πv·e_k)·f_k

name: explore             # the batch folder; each variant is explore-<id>
seed: 41                  # the batch seed: every variant's seed and random values come from it

shape:                    # SPEC §1, metres
  radius: 0.1             # R = Rs = Rc: the cap's and the back's radius
  height: 0.3             # H = Hc: length of the back, joint to tips
  cap:                    # half-ellipsoid, semi-axes in units of R: a head's proportions
    width: 0.9            # side to side (x)
    depth: 1.12           # front to back (y, toward the back)
    height: 1.08          # up to the crown (z)
  back:                   # the back follows the rim's ellipse
    tip_scale: 1.0        # varied below

sampling:                 # SPEC §1: a quarter of default.yaml's vertices
  segments: 512           # around the full turn of the cap (even; the back gets segments/2)
  cap_rings: 128          # along v on the cap, crown to rim
  back_rings: 256         # along v on the back, joint to tips

displacement:             # SPEC §2
  alpha: 0.02             # α: scale of the whole displacement
  flow: true              # keep the α·dPdv term of the paper
  waves:                  # a_i, b_i: crests across the strands
    - {freq: 2.75, amp: -0.25}  # both varied below
  locks:                  # c_j, d_j: grooves along the strands; freq whole
    - {freq: 7, amp: 0.1}     # freq varied below: the broad locks
    - {freq: 20, amp: 0.035}  # smaller clumps within them
    - {freq: 64, amp: 0.01}   # fine strand grooves
  sway:                   # e_k, f_k: strands swung sideways
    - {freq: 1, amp: 1.3}     # amp varied below: from straight down to a strong sweep
  noise:                  # noise_1/f = amp · Σ_o noise(freq·2^o·P/R + offset_o) / 2^o
    amp: 0.1              # varied below
    freq: 2.0             # cycles per R
    octaves: 5
    signed: true          # 2·noise − 1 (zero mean) instead of noise
    turbulence: false     # |2·noise − 1|, RenderMan's "dented" look

seam:                     # SPEC §3
  blend: 0.15             # C¹ blend band each side of the joint, fraction of v; 0: plain weld

decimate:                 # SPEC §4
  method: fast-simplification   # fast-simplification | pymeshlab | none
  target_faces: 20000     # faces to keep
  ratio: null             # or a fraction of the welded mesh's faces; not both
  lods: null              # or a LOD chain's face budgets, descending, LOD0 first

uv:                       # SPEC §5
  method: flow            # flow (strand-aligned) | xatlas | none
  resolution: 2048        # texels along a side
  padding: 4              # texels between charts
  layout: l-shape         # flow chart: l-shape | packed

material:                 # the paper's RenderMan plastic (§4)
  color: [0.20, 0.10, 0.04]   # Cs, linear RGB: chestnut brown
  roughness: 0.1          # RenderMan roughness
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

preview:                  # SPEC §7: small, for the review page and the contact sheet
  enabled: true
  width: 384
  height: 384
  view: side                 # three-quarter-back | back | side | front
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

variants:                 # SPEC §9: every grid point × every draw
  grid:
    shape.back.tip_scale: [0.9, 1.15, 1.4]      # narrowing, fuller, flared (A-line)
  count: 12
  random:
    displacement.waves.0.freq: {uniform: [1.5, 4.5]}    # crests along the strands
    displacement.waves.0.amp: {uniform: [-0.35, -0.05]} # their depth: ±1 to ±7 mm
    displacement.locks.0.freq: {uniform: [4, 16]}       # broad locks round the rim (whole)
    displacement.sway.0.amp: {uniform: [0.0, 3.0]}      # sideways sweep: up to ±3.8 cm
    displacement.noise.amp: {uniform: [0.0, 0.3]}       # how irregular
