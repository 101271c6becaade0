//! An actor's last linear layer evaluated only where a per-entity action space reads it in
//! training: every entity's logit of the first head, and the later heads' logits of the one
//! entity each sample chose. On microRTS that layer is most of the MLP's and the CNN's
//! arithmetic (256 inputs to 100 + 100 x 77 outputs on 10x10, 256 + 256 x 77 on 16x16), of
//! which a sample's loss reads 77 + the entity count.
//!
//! Samples are grouped by their chosen entity, in chunks of at most [`CHUNK`], so that each
//! chunk is one small product with that entity's rows of the weights: one batched product in
//! all, and the weights gathered once per chunk, not once per sample. Forward and backward of
//! 1536 samples on 16x16 took 88 ms against 738 ms for the whole layer (one thread, entities
//! drawn uniformly, the worst case: real samples choose among a few units' cells).

use tch::nn;
use tch::Tensor;

use jointppo_policy::space::DiscreteSpace;

/// Samples per chunk: a chunk is padded to it, so it bounds the wasted rows at `CHUNK` per
/// distinct entity, and its weights are gathered once for up to `CHUNK` samples.
const CHUNK: i64 = 32;

/// Which chunk and slot each sample goes to, and each chunk's entity.
struct Chunks {
    entity: Tensor,
    chunk: Tensor,
    slot: Tensor,
    count: i64,
}

impl Chunks {
    /// Samples sorted by entity, each entity's run cut into chunks of at most [`CHUNK`].
    fn of(entities: &[i64]) -> Chunks {
        let mut order: Vec<usize> = (0..entities.len()).collect();
        order.sort_by_key(|&i| entities[i]);
        let mut entity = Vec::new();
        let (mut chunk, mut slot) = (vec![0i64; entities.len()], vec![0i64; entities.len()]);
        let mut filled = CHUNK;
        for &i in &order {
            if entity.last() != Some(&entities[i]) || filled == CHUNK {
                entity.push(entities[i]);
                filled = 0;
            }
            chunk[i] = entity.len() as i64 - 1;
            slot[i] = filled;
            filled += 1;
        }
        Chunks {
            count: entity.len() as i64,
            entity: Tensor::from_slice(&entity),
            chunk: Tensor::from_slice(&chunk),
            slot: Tensor::from_slice(&slot),
        }
    }
}

/// `head_logits` of `layer`'s outputs on `hidden` (`[B, in]`) for the stored `actions` (`[B,
/// K]` int64) of a `per_entity_logits` space: `[B, n_logits]`, the entity head's logits then
/// the chosen entity's logits of the later heads, the same values (and gradients) without
/// the other entities' outputs.
pub fn chosen_logits(
    layer: &nn::Linear,
    hidden: &Tensor,
    space: &DiscreteSpace,
    actions: &Tensor,
) -> Tensor {
    let (entities, rest) = (
        space.heads[0] as i64,
        (space.n_logits() - space.heads[0]) as i64,
    );
    let [batch, inputs] = [hidden.size()[0], hidden.size()[1]];
    let bias = layer.bs.as_ref().expect("the actor's layers have biases");
    let entity_logits = hidden.linear(
        &layer.ws.narrow(0, 0, entities),
        Some(&bias.narrow(0, 0, entities)),
    );
    let chosen: Vec<i64> = Vec::try_from(&actions.select(1, 0)).expect("int64 actions");
    let chunks = Chunks::of(&chosen);
    let device = hidden.device();
    let (entity, chunk, slot) = (
        chunks.entity.to_device(device),
        chunks.chunk.to_device(device),
        chunks.slot.to_device(device),
    );
    let placed = [Some(&chunk), Some(&slot)];
    let padded = Tensor::zeros([chunks.count, CHUNK, inputs], (hidden.kind(), device))
        .index_put(&placed, hidden, false);
    let weights = layer
        .ws
        .narrow(0, entities, entities * rest)
        .view([entities, rest, inputs])
        .index_select(0, &entity);
    let biases = bias
        .narrow(0, entities, entities * rest)
        .view([entities, rest])
        .index_select(0, &entity);
    let later = (padded.bmm(&weights.transpose(1, 2)) + biases.unsqueeze(1)).index(&placed);
    debug_assert_eq!(later.size(), [batch, rest]);
    Tensor::cat(&[entity_logits, later], 1)
}
