"""The replay buffer's stored form (aer.learning.replay): compact/expand, and the in-place storage checkpointer."""

import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

from aer.geometry import NUM_DIRECTIONS, ROI
from aer.learning.replay import compact, expand, in_place_checkpointer


def transitions(count: int) -> TensorDict:
    """``count`` env-like transitions: heights in metres on the float16 grid, 0/1 target masks, random action masks."""
    def observation():
        return {"height": (torch.rand(count, 1, ROI, ROI) * 0.2).half().float(), "target_mask": (torch.rand(count, 1, ROI, ROI) > 0.9).float(),
                "action_mask": torch.rand(count, NUM_DIRECTIONS * ROI * ROI) > 0.5, "visibility": torch.rand(count, 1)}

    flags = {key: torch.zeros(count, 1, dtype=torch.bool) for key in ("done", "terminated", "truncated")}
    return TensorDict({**observation(), "action": torch.randint(NUM_DIRECTIONS * ROI * ROI, (count,)),
                       "next": {**observation(), "reward": torch.rand(count, 1), **flags}}, [count])


def test_expand_undoes_compact_exactly():
    torch.manual_seed(0)
    batch = transitions(3)
    stored = compact(batch)
    assert stored["height"].dtype == torch.float16 and stored["action_mask"].shape == (3, NUM_DIRECTIONS * ROI * ROI // 8)
    back = expand(stored)
    for key in batch.keys(include_nested=True, leaves_only=True):
        assert torch.equal(back[key], batch[key]), key


def test_in_place_checkpoint_keeps_transitions_in_the_storage_and_copies_once_the_margin_is_gone(tmp_path):
    """The storage checkpointer writes only a count while the next checkpoint's writes cannot reach the
    slots it holds, and a buffer loaded from it holds exactly those transitions; past the margin it copies."""

    def buffer():
        made = TensorDictReplayBuffer(storage=LazyMemmapStorage(10, scratch_dir=tmp_path / "storage", existsok=True), batch_size=2)
        made.storage.checkpointer = in_place_checkpointer(max_writes_between=3)  # as aer.learning.trainer.build does
        return made

    def items(first, count):
        return TensorDict({"x": torch.arange(first, first + count, dtype=torch.float32)[:, None].expand(count, 4).clone()}, [count])

    live = buffer()
    live.extend(items(0, 5))
    live.dumps(tmp_path / "ckpt")
    assert not list((tmp_path / "ckpt/storage").rglob("*.memmap"))  # 5 + 3 <= 10: nothing copied
    live.extend(items(100, 2))  # written after the checkpoint, then the process dies
    resumed = buffer()
    resumed.loads(tmp_path / "ckpt")
    assert len(resumed) == 5 and resumed.storage[:5]["x"][:, 0].tolist() == [0, 1, 2, 3, 4]

    resumed.extend(items(5, 3))  # 8 + 3 > 10: the next write could wrap onto held slots
    resumed.dumps(tmp_path / "ckpt2")
    assert list((tmp_path / "ckpt2/storage").rglob("*.memmap"))
    resumed.extend(items(200, 4))  # wraps: overwrites slots 8, 9, 0 and 1
    again = buffer()
    again.loads(tmp_path / "ckpt2")
    assert len(again) == 8 and again.storage[:8]["x"][:, 0].tolist() == [0, 1, 2, 3, 4, 5, 6, 7]
