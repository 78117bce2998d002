/// A kd-tree node in 8 bytes.
///
/// Interior: `word = (children << 2) | axis`, `data` = the split position's bits; the two
/// children sit side by side, below the plane at `children` and above it at `children + 1`, so
/// a ray picks its near child by arithmetic on its direction's sign and both share a cache line.
/// Leaf: `word = (prim_count << 2) | 3`, `data` = offset of its first entry in the primitive list
/// while building, of its first triangle packet in the finished tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(8))]
pub struct KdNode {
    word: u32,
    data: u32,
}

pub const LEAF_FLAG: u32 = 3;
/// Largest child index or primitive count a node can hold (30 bits).
pub const MAX_NODE_FIELD: u32 = (1 << 30) - 1;

impl KdNode {
    pub const PLACEHOLDER: KdNode = KdNode { word: LEAF_FLAG, data: 0 };

    pub fn leaf(first_prim: u32, count: u32) -> Self {
        debug_assert!(count <= MAX_NODE_FIELD);
        Self { word: (count << 2) | LEAF_FLAG, data: first_prim }
    }

    pub fn interior(axis: usize, split: f32, children: u32) -> Self {
        debug_assert!(axis < 3 && children <= MAX_NODE_FIELD);
        Self { word: (children << 2) | axis as u32, data: split.to_bits() }
    }

    #[inline(always)]
    pub fn is_leaf(&self) -> bool {
        self.word & 3 == LEAF_FLAG
    }

    #[inline(always)]
    pub fn axis(&self) -> usize {
        (self.word & 3) as usize
    }

    #[inline(always)]
    pub fn split(&self) -> f32 {
        f32::from_bits(self.data)
    }

    /// Index of the below child; the above child follows it.
    #[inline(always)]
    pub fn children(&self) -> u32 {
        self.word >> 2
    }

    #[inline(always)]
    pub fn prim_count(&self) -> u32 {
        self.word >> 2
    }

    /// A leaf's first entry in the builder's primitive list.
    #[inline(always)]
    pub fn first_prim(&self) -> u32 {
        self.data
    }

    /// A finished tree's leaf: its first triangle packet.
    #[inline(always)]
    pub fn first_packet(&self) -> u32 {
        self.data
    }
}
