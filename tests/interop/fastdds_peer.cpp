// fastdds_peer: an eProsima Fast DDS 2.9 participant speaking skyflock's wire types,
// for the interoperability tests (tests/test_interop.py).
//
//   fastdds_peer sub DOMAIN N TIMEOUT
//       Read skyflock_vehicle_state (reliable, keep-all, volatile). Prints "MATCHED k"
//       whenever the number of matched writers changes, and one line per sample:
//         SAMPLE vehicle_id seq <15 doubles as 16-hex-digit bit patterns> role mode
//       (stamp, position[3], velocity[3], acceleration[3], attitude[3], rates[3]).
//       Exits 0 after N samples, 3 after TIMEOUT seconds without them.
//
//   fastdds_peer pub DOMAIN SECONDS X Y Z
//       Act as skyflock's leader (vehicle 0): one FormationConfig (TRANSIENT_LOCAL,
//       reliable, keep-last 1), then VehicleState at 100 Hz for SECONDS, hovering at
//       (X, Y, Z), stamped with wall-clock UNIX time. Prints "MATCHED k" when the number
//       of matched state readers changes and "PUBLISHED n" at the end.
//
// The participant is configured only from the loopback profile (fastdds_loopback.xml,
// path from $SKYFLOCK_FASTDDS_PROFILE or the one compiled in), and the program refuses
// to run unless that profile disables the builtin transports and keeps every locator
// on 127.0.0.1 with no multicast. SIGINT/SIGTERM end either mode cleanly.

#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <thread>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include "skyflockPubSubTypes.h"

#ifndef SKYFLOCK_FASTDDS_PROFILE
#define SKYFLOCK_FASTDDS_PROFILE "fastdds_loopback.xml"
#endif

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;

namespace {

const char* const PROFILE_NAME = "skyflock_loopback";
const char* const STATE_TOPIC = "skyflock_vehicle_state";
const char* const CONFIG_TOPIC = "skyflock_formation_config";

std::atomic<bool> g_stop{false};

void on_signal(int)
{
    g_stop = true;
}

int fail(const std::string& msg)
{
    std::fprintf(stderr, "fastdds_peer: %s\n", msg.c_str());
    return 2;
}

bool loopback_locators(const eprosima::fastdds::rtps::LocatorList& list, const char* what, std::string& err)
{
    if (list.empty())
    {
        err = std::string(what) + " is empty (Fast DDS would fill in defaults on every interface)";
        return false;
    }
    for (const Locator_t& loc : list)
    {
        if (loc.kind != LOCATOR_KIND_UDPv4 || IPLocator::toIPv4string(loc) != "127.0.0.1")
        {
            err = std::string(what) + " holds a locator that is not UDPv4 127.0.0.1";
            return false;
        }
    }
    return true;
}

// The profile must keep everything on loopback; anything else is refused.
bool check_loopback(const DomainParticipantQos& qos, std::string& err)
{
    if (qos.transport().use_builtin_transports)
    {
        err = "profile leaves the builtin transports (all interfaces, SHM) enabled";
        return false;
    }
    if (qos.transport().user_transports.empty())
    {
        err = "profile defines no user transport";
        return false;
    }
    for (const auto& t : qos.transport().user_transports)
    {
        auto udp = std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(t);
        if (!udp || udp->interfaceWhiteList.size() != 1 || udp->interfaceWhiteList[0] != "127.0.0.1")
        {
            err = "every user transport must be UDPv4 whitelisted to 127.0.0.1 only";
            return false;
        }
    }
    const auto& wp = qos.wire_protocol();
    if (!wp.builtin.metatrafficMulticastLocatorList.empty() || !wp.default_multicast_locator_list.empty())
    {
        err = "profile has multicast locators";
        return false;
    }
    return loopback_locators(wp.builtin.metatrafficUnicastLocatorList, "metatrafficUnicastLocatorList", err) &&
           loopback_locators(wp.default_unicast_locator_list, "defaultUnicastLocatorList", err) &&
           loopback_locators(wp.builtin.initialPeersList, "initialPeersList", err);
}

DomainParticipant* make_participant(int domain)
{
    const char* env = std::getenv("SKYFLOCK_FASTDDS_PROFILE");
    std::string path = env && *env ? env : SKYFLOCK_FASTDDS_PROFILE;
    auto* factory = DomainParticipantFactory::get_instance();
    if (factory->load_XML_profiles_file(path) != ReturnCode_t::RETCODE_OK)
    {
        fail("cannot load the loopback profile " + path);
        return nullptr;
    }
    DomainParticipantQos qos;
    if (factory->get_participant_qos_from_profile(PROFILE_NAME, qos) != ReturnCode_t::RETCODE_OK)
    {
        fail(std::string("profile ") + PROFILE_NAME + " not found in " + path);
        return nullptr;
    }
    std::string err;
    if (!check_loopback(qos, err))
    {
        fail("refusing to start: " + err);
        return nullptr;
    }
    DomainParticipant* p = factory->create_participant(domain, qos);
    if (!p)
    {
        fail("create_participant failed");
    }
    return p;
}

void destroy(DomainParticipant* p)
{
    if (p)
    {
        p->delete_contained_entities();
        DomainParticipantFactory::get_instance()->delete_participant(p);
    }
}

uint64_t bits(double d)
{
    uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    return u;
}

void print_sample(const skyflock::VehicleState& s)
{
    char buf[1024];
    int n = std::snprintf(buf, sizeof buf, "SAMPLE %d %u %016llx", static_cast<int>(s.vehicle_id()),
                          static_cast<unsigned>(s.seq()), static_cast<unsigned long long>(bits(s.stamp())));
    const std::array<double, 3>* arrays[] = {&s.position(), &s.velocity(), &s.acceleration(), &s.attitude(),
                                             &s.rates()};
    for (const auto* a : arrays)
    {
        for (double d : *a)
        {
            n += std::snprintf(buf + n, sizeof buf - n, " %016llx", static_cast<unsigned long long>(bits(d)));
        }
    }
    std::snprintf(buf + n, sizeof buf - n, " %d %d", static_cast<int>(s.role()), static_cast<int>(s.mode()));
    std::printf("%s\n", buf);
    std::fflush(stdout);
}

int run_sub(int domain, long want, double timeout)
{
    DomainParticipant* p = make_participant(domain);
    if (!p)
    {
        return 2;
    }
    TypeSupport type(new skyflock::VehicleStatePubSubType());
    type.register_type(p);
    Topic* topic = p->create_topic(STATE_TOPIC, type.get_type_name(), TOPIC_QOS_DEFAULT);
    Subscriber* sub = p->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    DataReaderQos rq = DATAREADER_QOS_DEFAULT;
    rq.reliability().kind = RELIABLE_RELIABILITY_QOS;
    rq.history().kind = KEEP_ALL_HISTORY_QOS;
    rq.durability().kind = VOLATILE_DURABILITY_QOS;
    DataReader* reader = topic && sub ? sub->create_datareader(topic, rq) : nullptr;
    if (!reader)
    {
        destroy(p);
        return fail("cannot create the VehicleState reader");
    }
    auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
    long got = 0;
    int32_t matched = -1;
    skyflock::VehicleState s;
    SampleInfo info;
    while (got < want && !g_stop && std::chrono::steady_clock::now() < end)
    {
        SubscriptionMatchedStatus st;
        reader->get_subscription_matched_status(st);
        if (st.current_count != matched)
        {
            matched = st.current_count;
            std::printf("MATCHED %d\n", matched);
            std::fflush(stdout);
        }
        bool any = false;
        while (got < want && reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK)
        {
            any = true;
            if (info.valid_data)
            {
                print_sample(s);
                ++got;
            }
        }
        if (!any)
        {
            reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 2000000));
        }
    }
    destroy(p);
    std::fprintf(stderr, "fastdds_peer sub: %ld of %ld samples\n", got, want);
    return got >= want ? 0 : 3;
}

double wall_clock()
{
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

int run_pub(int domain, double seconds, double x, double y, double z)
{
    DomainParticipant* p = make_participant(domain);
    if (!p)
    {
        return 2;
    }
    TypeSupport stype(new skyflock::VehicleStatePubSubType());
    TypeSupport ctype(new skyflock::FormationConfigPubSubType());
    stype.register_type(p);
    ctype.register_type(p);
    Publisher* pub = p->create_publisher(PUBLISHER_QOS_DEFAULT);
    Topic* ctopic = p->create_topic(CONFIG_TOPIC, ctype.get_type_name(), TOPIC_QOS_DEFAULT);
    Topic* stopic = p->create_topic(STATE_TOPIC, stype.get_type_name(), TOPIC_QOS_DEFAULT);

    DataWriterQos cq = DATAWRITER_QOS_DEFAULT;
    cq.reliability().kind = RELIABLE_RELIABILITY_QOS;
    cq.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
    cq.history().kind = KEEP_LAST_HISTORY_QOS;
    cq.history().depth = 1;
    cq.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100000000);
    DataWriter* cw = pub && ctopic ? pub->create_datawriter(ctopic, cq) : nullptr;

    DataWriterQos sq = DATAWRITER_QOS_DEFAULT;
    sq.reliability().kind = RELIABLE_RELIABILITY_QOS;
    sq.history().kind = KEEP_ALL_HISTORY_QOS;
    sq.durability().kind = VOLATILE_DURABILITY_QOS;
    // Heartbeat every 100 ms, not Fast DDS's default 3 s: a newly matched Cyclone reader
    // gets in sync with this writer only at a heartbeat, and drops what came before.
    sq.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100000000);
    DataWriter* sw = pub && stopic ? pub->create_datawriter(stopic, sq) : nullptr;
    if (!cw || !sw)
    {
        destroy(p);
        return fail("cannot create the writers");
    }

    skyflock::FormationConfig c;
    c.leader_id(0);
    c.radius(3.0);
    c.spacing(2.0);
    c.center_gain(2.0);
    c.repulsion_gain(15.0);
    c.damping(2.5);
    c.damping_mode("absolute");
    c.plane("horizontal");
    c.altitude_offset(0.0);
    c.shape("ring");
    if (!cw->write(&c))
    {
        destroy(p);
        return fail("FormationConfig write failed");
    }

    skyflock::VehicleState s;
    s.vehicle_id(0);
    s.position({x, y, z});
    s.velocity({0.0, 0.0, 0.0});
    s.acceleration({0.0, 0.0, 0.0});
    s.attitude({0.0, 0.0, 0.0});
    s.rates({0.0, 0.0, 0.0});
    s.role(0);
    s.mode(0);

    const auto period = std::chrono::microseconds(10000);  // 100 Hz
    const auto t0 = std::chrono::steady_clock::now();
    const auto end = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(seconds));
    auto next = t0;
    uint32_t seq = 0;
    int32_t matched = -1;
    while (!g_stop && next < end)
    {
        PublicationMatchedStatus st;
        sw->get_publication_matched_status(st);
        if (st.current_count != matched)
        {
            matched = st.current_count;
            std::printf("MATCHED %d\n", matched);
            std::fflush(stdout);
        }
        s.seq(++seq);
        s.stamp(wall_clock());
        sw->write(&s);
        next += period;
        std::this_thread::sleep_until(next);
    }
    std::printf("PUBLISHED %u\n", seq);
    std::fflush(stdout);
    destroy(p);
    return 0;
}

int usage()
{
    std::fprintf(stderr,
                 "usage: fastdds_peer sub DOMAIN N TIMEOUT\n"
                 "       fastdds_peer pub DOMAIN SECONDS X Y Z\n");
    return 1;
}

}  // namespace

int main(int argc, char** argv)
{
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    if (argc < 2)
    {
        return usage();
    }
    std::string mode = argv[1];
    try
    {
        if (mode == "sub" && argc == 5)
        {
            return run_sub(std::stoi(argv[2]), std::stol(argv[3]), std::stod(argv[4]));
        }
        if (mode == "pub" && argc == 7)
        {
            return run_pub(std::stoi(argv[2]), std::stod(argv[3]), std::stod(argv[4]), std::stod(argv[5]),
                           std::stod(argv[6]));
        }
    }
    catch (const std::exception& e)
    {
        std::fprintf(stderr, "fastdds_peer: bad argument (%s)\n", e.what());
        return 1;
    }
    return usage();
}
