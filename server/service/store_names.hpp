// The store's names (server/store) the service uses unqualified: one list, so the service's
// code reads as before the store had a layer of its own, and nothing else of store:: leaks in.
#pragma once

#include "store/job.hpp"
#include "store/job_store.hpp"
#include "store/lease_keeper.hpp"
#include "store/open_store.hpp"

namespace hbake::service {

using store::inputs_digest;
using store::is_final;
using store::job_etag;
using store::JobRecord;
using store::JobRevision;
using store::JobState;
using store::JobStore;
using store::LeaseKeeper;
using store::LeaseOptions;
using store::LostJob;
using store::open_job_store;
using store::parse_state;
using store::ProgressAck;
using store::qualified_device;
using store::request_hash;
using store::same_request;
using store::state_name;
using store::utc_now;
using store::utc_time;
using store::worker_of;
using store::WorkerRecord;

}  // namespace hbake::service
