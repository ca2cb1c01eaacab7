"""Training and inference engines: the training loop (DDP-aware) and streamed evaluation."""

from reliocc.engine.infer import RAW, Evaluation, collect_voxel_outputs, evaluate_loader, run_evaluation, save_samples_npz
from reliocc.engine.logs import log_columns, write_training_log
from reliocc.engine.train import EpochBatches, EpochRecord, TrainSettings, TrainingDiverged, derive_seed, train_model

__all__ = [
    "RAW", "EpochBatches", "EpochRecord", "Evaluation", "TrainSettings", "TrainingDiverged",
    "collect_voxel_outputs", "derive_seed", "evaluate_loader", "log_columns", "run_evaluation",
    "save_samples_npz", "train_model", "write_training_log",
]
