<?xml version="1.0" encoding="UTF-8"?>
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <!-- 350 kW truck charger at the service node (68 km) -->
    <chargingStation id="cs_service_68km" lane="service_68km_0" startPos="140.00" endPos="295.00" power="350000" efficiency="0.95" name="service node 68 km"/>
</additional>
