<?xml version="1.0" encoding="UTF-8"?>
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <!-- 150 kW depot charger at the end of the yard -->
    <chargingStation id="cs_depot" lane="depot_yard_in_0" startPos="30.00" endPos="145.00" power="150000" efficiency="0.95" name="depot charger"/>
</additional>
