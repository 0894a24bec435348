# game-ready.yaml with hair cards (SPEC §13): 20,000 strands grown through the shell, five
# card levels on MetaHuman's vertex budgets, the shell's LOD chain and texture set beside them.
# hairgen config: a game-ready asset (SPEC §4, §5, §10). default.yaml's look as an engine draws
# it: a LOD chain of 50k, 12k and 3k triangles on one packed flow layout (every level shares the
# texture), each level with its own 8-bit tangent-space normal map baked from the full-resolution
# surface (its grooves and locks at every distance; 2048², 1024², 512² as the levels fall), and
# anisotropic highlights across the strands (glTF KHR_materials_anisotropy), and the texture
# set for engines every level shares (colour, occlusion, root, id, depth). Files:
# wavy-hair-game_LOD<n>.obj/.mtl/.glb and _LOD<n>_normal.png, wavy-hair-game_<map>.png, one USD
# with a variantSet LOD.
# default.yaml explains every key.

name: wavy-hair-cards     # asset name and output folder
seed: 7                   # every random draw (noise offsets) comes from it

shape:                    # SPEC §1, metres
  radius: 0.1             # R = Rs = Rc: the cap's and the back's radius
  height: 0.3             # H = Hc: length of the back, joint to tips
  cap:                    # half-ellipsoid, semi-axes in units of R (1: the paper's hemisphere)
    width: 1.0            # side to side (x)
    depth: 1.0            # front to back (y, toward the back)
    height: 1.0           # up to the crown (z)
  back:                   # the back follows the rim's ellipse
    tip_scale: 1.0        # width at the tips relative to the rim: > 1 flares, < 1 narrows

sampling:                 # SPEC §1: intervals of the (u, v) grid
  segments: 1024          # around the full turn of the cap (even; the back gets segments/2)
  cap_rings: 256          # along v on the cap, crown to rim
  back_rings: 512         # along v on the back, joint to tips

displacement:             # SPEC §2
  alpha: 0.02             # α: scale of the whole displacement
  flow: true              # keep the α·dPdv term of the paper
  waves:                  # a_i, b_i: crests across the strands
    # crests 11 cm apart down the back, 5.7 cm over the cap; the cap ends on a crest, which the
    # weld carries over the joint (no ring there); amp < 0: a trough, not a crest, round the crown
    - {freq: 2.75, amp: -0.25}
  locks:                  # c_j, d_j: grooves along the strands; freq whole
    - {freq: 7, amp: 0.1}     # a few broad locks (9 cm apart at the rim)
    - {freq: 20, amp: 0.035}  # smaller clumps within them
    - {freq: 64, amp: 0.01}   # fine strand grooves (1 cm apart), shallow
  sway:                   # e_k, f_k: strands swung sideways
    - {freq: 1, amp: 1.3}     # one slow S down the back (±1.6 cm), a twist about the crown
  noise:                  # noise_1/f = amp · Σ_o noise(freq·2^o·P/R + offset_o) / 2^o
    amp: 0.1              # breaks the sines' regularity: about ±1 mm
    freq: 2.0             # cycles per R: clumps of 5 cm, down to 3 mm at the 5th octave
    octaves: 5
    signed: true          # 2·noise − 1 (zero mean) instead of noise
    turbulence: false     # |2·noise − 1|, RenderMan's "dented" look

seam:                     # SPEC §3
  blend: 0.15             # C¹ blend band each side of the joint, fraction of v; 0: plain weld
                          # (also how far the crown eases into the pole: 2.4 cm of meridian)

decimate:                 # SPEC §4
  method: fast-simplification   # fast-simplification | pymeshlab | none
  target_faces: null      # faces to keep; null (and no ratio): 50000
  ratio: null             # or a fraction of the welded mesh's faces; not both
  lods: [50000, 12000, 3000]  # LOD0, LOD1, LOD2: near, mid-distance, far

uv:                       # SPEC §5
  method: flow            # flow (strand-aligned) | xatlas | none
  resolution: 2048        # texels along a side
  padding: 4              # texels between charts
  layout: packed          # the cap's last quarter turn a second chart beside the back:
                          #   ~75 % of the square instead of ~43 %

material:                 # the paper's RenderMan plastic (§4)
  color: [0.20, 0.10, 0.04]   # Cs, linear RGB: chestnut brown
  roughness: 0.1          # RenderMan roughness
  specular: 0.5           # Ks
  diffuse: 0.5            # Kd
  ambient: 1.0            # Ka
  anisotropy: 0.6         # glTF KHR_materials_anisotropy: the highlight stretched across
                          #   the strands
  root_color: null        # the colour map (bake.maps: [color]): linear RGB at the roots,
                          #   null: color
  tip_color: null         # ... and at the tips; null: color
  variation: {hue: 0.02, value: 0.15}   # the colour map's spread per lock and strand: hue
                          #   turn (of the wheel), value change (fraction)

bake:                     # SPEC §10: maps from the exact surface, on the flow chart
  resolution: [2048, 1024, 512]   # texels along a side of each level's map, LOD0 first
  maps: [normal, color, occlusion, root, id, depth]   # a tangent-space normal map per
                          #   level (MikkTSpace: the frame every engine derives from the UVs;
                          #   TANGENT along +U, across the strands) and the texture set for
                          #   engines, one for every level: base colour, ambient occlusion and
                          #   the hair shaders' root, id and depth
  bits: 8                 # 8-bit PNG, as games ship them (16: film)
  normal_convention: opengl   # opengl (green up: glTF, Blender, Unity) | directx (Unreal)

export:                   # SPEC §6
  formats: [obj, glb, usd]
  usd_format: usda        # usda | usdc | usdz

preview:                  # SPEC §7
  enabled: true
  width: 1024
  height: 1024
  view: three-quarter-back   # three-quarter-back | back | side | front
  head: true              # a mannequin head inside the shell (the preview only)

head: null                # SPEC §11: {mesh: a head file, units: auto, up, forward,
                          #   clearance: 0.005, rim: 0}: fit the shell to a character

strands:                  # SPEC §12: curves grown through the hair (count 0: none)
  count: 20000            # 0..2000000 strands: the cards' clumps are drawn from them
  points: 32              # 4..64 points per strand, evenly spaced by arc length
  thickness: 0.01         # the hair's depth under the shell, metres (the roots' scalp)
  width: {root: 0.0002, tip: 0.00005}   # metres, tapering root -> tip
  clump: 0.0              # 0..1: gather strands toward the ridges between the locks
  length_jitter: 0.0      # 0..1: the largest fraction a strand is shortened by

cards:                    # SPEC §13: hair cards from the strands, every level on one atlas
  lods: [1000, 500, 300, 100, 50]   # clumps per level, LOD0 first, strictly descending
  per_clump: 1            # 1 | 3 (three cards round a clump) | crossed (two at ±45°)
  flyaways: 0             # one-strand cards at LOD0
  budgets: null           # card vertices per level; null: MetaHuman's 30000 ... 1500
  atlas:
    resolution: 2048      # texels along the atlas's side, shared by every level
    textures: 32          # unique card textures: similar cards share one
    reserve: 0.25         # the share kept for later levels' wider cards
  alpha:
    mode: mask            # mask (alpha-tested) | blend (faces ordered inner to outer)
    cutoff: 0.5           # the alpha test's threshold, in (0, 1)

limits:                   # SPEC §8: refuse a bigger config up front
  max_vertices: 40000000

variants: null            # batch only (SPEC §9): {grid: {dotted.key: [values]}, count: N,
                          #   random: {dotted.key: {uniform: [lo, hi]} | {choice: [values]}}}
