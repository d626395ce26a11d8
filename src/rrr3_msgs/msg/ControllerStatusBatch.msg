# The controller's statuses of a span of samples, in one message for a recorder in another
# process (the controller's status_batch_samples): exactly the messages the controller made for
# controller/status over the span (with its decimation and the statuses on changes), in order,
# whatever the live topic carries (docs/recording.md, "Batches").
uint64 sequence                      # 0, 1, 2 ... per batch: a gap means a lost batch
ControllerStatus[] status            # controller/status
