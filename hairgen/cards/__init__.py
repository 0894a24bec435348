"""Hair cards from the same look (SPEC §13): textured strips along the strands' clumps, every
level on one atlas.

    clumps.py    the strands grouped into each level's cards, seeded; a level's clumps the
                 unions of the level before's (fewer, wider)
    strips.py    a card per clump (or three, or two crossed): its rows along the clump's
                 centre curve, its width and facing (`cardset.CardLevel`)
    fit.py       the welded shell the cards are fitted in: every vertex in the hair, the
                 rows' frames
    atlas.py     the atlas every level shares: similar cards on one texture, rectangles by
                 physical size under one scale, padded, a reserve for later levels
    textures.py  each card texture rasterised from its clump's strands in card space
    assemble.py  a level's cards as a mesh on the atlas (`cardset.CardMesh`)
"""
