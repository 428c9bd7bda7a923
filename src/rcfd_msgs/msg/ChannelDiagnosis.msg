# Health of one observation channel (used inside Diagnosis).
string name             # "<joint>/position" or "<joint>/velocity"
float32 anomaly_score   # larger = more likely corrupted; threshold from the model's calibration
bool corrupted          # score above threshold
float32 observed        # value received
float32 repaired        # value used by the policy (== observed when not corrupted)
